//! The core's layering (`docs/engine.md`, "Layers"): a module uses only modules of lower layers
//! (and its own submodules). Read off the sources: every `crate::module` path outside comments.
//!
//! `KNOWN_UPWARD` lists upward uses that are allowed for a while; it is empty since the plants
//! read their fields through `plant::PlantConfig` and the scenario its block
//! (`scenario::ScenarioConfig`). The test also fails when a listed use has gone, so the list can
//! only shrink.

use std::collections::BTreeSet;
use std::path::Path;

/// The layers, lowest first. A module may use modules of its own or a lower layer; within a
/// layer, only the pairs written in `SAME_LAYER`.
const LAYERS: &[&[&str]] = &[
    // leaves: the error type; the byte codec, named values, the CPU, the network's kernels
    &["error"],
    &["codec", "fields", "cpu", "kernels"],
    // the math library, the generators, the temperature law and the expression language (its tape calls the math library)
    &["math"],
    &["law", "randomness", "robust", "expression"],
    // the numerics block (the step, the generators' choice, the math library)
    &["numerics"],
    // the network and the projection on its weights
    &["network"],
    &["projection"],
    // the update law's block (its projection is one of its conventions)
    &["update_law"],
    // the parts: the plants and the scenario ingredients
    &["plant"],
    &["scenario"],
    // the run's configuration composes the parts' blocks
    &["config"],
    &["published", "certificate", "report"],
    // the stepper
    &["simulation"],
    // above the stepper: the shield, batches, whole runs
    &["shield"],
    &["batch", "run"],
];

/// Uses between modules of one layer that are allowed (user, used).
const SAME_LAYER: &[(&str, &str)] = &[];

/// Upward uses still there: none.
const KNOWN_UPWARD: &[(&str, &str)] = &[];

fn layer_of(module: &str) -> usize {
    LAYERS
        .iter()
        .position(|layer| layer.contains(&module))
        .unwrap_or_else(|| panic!("module {module} is in no layer: add it to LAYERS (and docs/engine.md)"))
}

/// The crate's top-level modules: the files and folders of `src/` (a `crate::name` path to
/// anything else is a macro exported at the crate root, such as `crate::for_each_plant!`).
fn modules(src: &Path) -> BTreeSet<String> {
    std::fs::read_dir(src)
        .unwrap()
        .map(|entry| entry.unwrap().path())
        .filter_map(|path| path.file_stem().map(|stem| stem.to_str().unwrap().to_owned()))
        .filter(|name| name != "lib")
        .collect()
}

/// `(module, used module)` for every `crate::used` path in the non-comment code under `src/`.
fn uses() -> BTreeSet<(String, String)> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let modules = modules(&src);
    let mut found = BTreeSet::new();
    let mut stack = vec![src.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
                continue;
            }
            if path.extension().is_none_or(|e| e != "rs") {
                continue;
            }
            let relative = path.strip_prefix(&src).unwrap();
            let module = relative.components().next().unwrap().as_os_str().to_str().unwrap().trim_end_matches(".rs");
            if module == "lib" {
                continue;
            }
            let text = std::fs::read_to_string(&path).unwrap();
            for line in text.lines() {
                let code = line.split("//").next().unwrap();
                let mut rest = code;
                while let Some(at) = rest.find("crate::") {
                    rest = &rest[at + "crate::".len()..];
                    let used: String = rest.chars().take_while(|c| c.is_ascii_lowercase() || *c == '_').collect();
                    if modules.contains(&used) && used != module {
                        found.insert((module.to_owned(), used));
                    }
                }
            }
        }
    }
    found
}

#[test]
fn no_core_module_uses_a_module_above_it() {
    let uses = uses();
    assert!(uses.len() > 20, "the scan found too few uses ({}): is it reading the sources?", uses.len());
    let mut upward = Vec::new();
    for (module, used) in &uses {
        let (from, to) = (layer_of(module), layer_of(used));
        let allowed = to < from || SAME_LAYER.contains(&(module.as_str(), used.as_str()));
        let known = KNOWN_UPWARD.contains(&(module.as_str(), used.as_str()));
        if !allowed && !known {
            upward.push(format!("{module} (layer {from}) uses {used} (layer {to})"));
        }
    }
    assert!(upward.is_empty(), "uses against the layering:\n{}", upward.join("\n"));
    for (module, used) in KNOWN_UPWARD {
        assert!(
            uses.contains(&(module.to_string(), used.to_string())),
            "{module} no longer uses {used}: remove the pair from KNOWN_UPWARD"
        );
    }
}

#[test]
fn the_scan_sees_a_use_it_must_see() {
    // The stepper builds on the configuration: if the scan missed this, it would miss others.
    assert!(uses().contains(&("simulation".to_owned(), "config".to_owned())));
}
