//! The module graph of facecap-aam stays acyclic (issue #12: "no two modules import each
//! other"): each module's `crate::NAME` references outside comments are its edges, and
//! no module may reach itself through them. ARCHITECTURE.md describes the layers.

use std::collections::{BTreeMap, BTreeSet};

fn edges() -> BTreeMap<String, BTreeSet<String>> {
    let src = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut modules: BTreeMap<String, String> = BTreeMap::new();
    for e in std::fs::read_dir(&src).expect("src folder") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|x| x == "rs") {
            let name = p.file_stem().expect("stem").to_string_lossy().into_owned();
            if name != "lib" {
                modules.insert(name, std::fs::read_to_string(&p).expect("source"));
            }
        }
    }
    let names: BTreeSet<String> = modules.keys().cloned().collect();
    modules
        .iter()
        .map(|(m, text)| {
            let mut out = BTreeSet::new();
            for line in text.lines().filter(|l| !l.trim_start().starts_with("//")) {
                for (i, _) in line.match_indices("crate::") {
                    let rest = &line[i + "crate::".len()..];
                    let id: String = rest
                        .chars()
                        .take_while(|c| c.is_alphanumeric() || *c == '_')
                        .collect();
                    if names.contains(&id) && id != *m {
                        out.insert(id);
                    }
                }
            }
            (m.clone(), out)
        })
        .collect()
}

#[test]
fn no_module_reaches_itself() {
    let g = edges();
    assert!(g.len() > 10, "modules found: {:?}", g.keys());
    // model is below the builder, the fitter and the tracker.
    assert!(!g["model"].contains("predict") && !g["model"].contains("quality"));
    assert!(g["build"].contains("predict") && g["track"].contains("model"));
    for start in g.keys() {
        // Depth-first search for a path back to `start`.
        let mut stack: Vec<(String, Vec<String>)> = vec![(start.clone(), vec![start.clone()])];
        let mut seen = BTreeSet::new();
        while let Some((m, path)) = stack.pop() {
            for n in &g[&m] {
                assert!(n != start, "module cycle: {} -> {n}", path.join(" -> "));
                if seen.insert(n.clone()) {
                    let mut p = path.clone();
                    p.push(n.clone());
                    stack.push((n.clone(), p));
                }
            }
        }
    }
}
