//! The README shows the same protocol examples as the golden files.

use std::path::Path;

#[test]
fn readme_lists_every_golden_message_verbatim() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let readme = std::fs::read_to_string(root.join("README.md")).unwrap();
    let mut checked = 0;
    for entry in std::fs::read_dir(root.join("proto/golden")).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_stem().unwrap().to_string_lossy().to_string();
        if name == "snapshot" {
            continue; // too long for the README; described in words there
        }
        let value: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        let prefix = format!("{name}: ");
        let shown = readme
            .lines()
            .find_map(|l| l.strip_prefix(&prefix))
            .unwrap_or_else(|| panic!("README shows no `{prefix}` example"));
        let shown: serde_json::Value = serde_json::from_str(shown)
            .unwrap_or_else(|e| panic!("README's {name} example is not JSON: {e}"));
        assert_eq!(
            shown, value,
            "README's {name} example differs from its golden file"
        );
        checked += 1;
    }
    assert!(checked >= 9, "only {checked} golden files found");
}
