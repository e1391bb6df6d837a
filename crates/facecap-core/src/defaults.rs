//! Settings structs with their defaults beside their fields.
//!
//! Every stage of facecap has a settings struct whose `Default` is the measured best
//! choice; written by hand, each field is named twice (in the struct and in its
//! `Default`), and the two lists drift apart. [`with_defaults!`](crate::with_defaults)
//! writes the struct and its `Default` from one list, each field with its default:
//!
//! ```
//! facecap_core::with_defaults! {
//!     /// How to look.
//!     #[derive(Debug, Clone, PartialEq)]
//!     pub struct Look {
//!         /// Candidate scales.
//!         pub scales: Vec<f64> = vec![0.8, 1.0, 1.25],
//!         /// Grid step.
//!         pub step: f64 = 0.25,
//!     }
//! }
//! let l = Look::default();
//! assert_eq!((l.scales.len(), l.step), (3, 0.25));
//! ```

/// A struct and its `Default` from one list of `field: Type = default` (see
/// [`crate::defaults`]). Attributes and doc comments of the struct and of each field are
/// kept as written.
#[macro_export]
macro_rules! with_defaults {
    (
        $(#[$meta:meta])*
        $vis:vis struct $name:ident {
            $(
                $(#[$fmeta:meta])*
                $fvis:vis $field:ident : $ty:ty = $default:expr
            ),* $(,)?
        }
    ) => {
        $(#[$meta])*
        $vis struct $name {
            $(
                $(#[$fmeta])*
                $fvis $field: $ty,
            )*
        }

        impl ::core::default::Default for $name {
            fn default() -> Self {
                $name {
                    $($field: $default,)*
                }
            }
        }
    };
}
