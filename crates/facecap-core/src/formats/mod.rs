//! Shape file formats (in progress)
