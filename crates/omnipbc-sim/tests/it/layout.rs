//! Where the tests of this crate live: `tests/it` only, since the library is built without its
//! test harness (`[lib] test = false` in Cargo.toml), so a unit test in `src/` would never run.

use std::path::Path;

fn rust_files(dir: &Path, out: &mut Vec<std::path::PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display())) {
        let p = e.expect("entry").path();
        if p.is_dir() {
            rust_files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

#[test]
fn the_library_has_no_unit_tests() {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    rust_files(&src, &mut files);
    assert!(
        files.len() > 20,
        "{} files under {}",
        files.len(),
        src.display()
    );
    let manifest =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.toml"))
            .expect("Cargo.toml");
    assert!(
        manifest.contains("[lib]\ntest = false"),
        "Cargo.toml: [lib] test = false"
    );
    let with_tests: Vec<String> = files
        .iter()
        .filter(|p| {
            let text = std::fs::read_to_string(p).expect("source");
            text.contains("#[test]") || text.contains("#[cfg(test)]")
        })
        .map(|p| p.display().to_string())
        .collect();
    assert!(
        with_tests.is_empty(),
        "unit tests in {with_tests:?} would never run (the library has `test = false`): move \
         them into tests/it"
    );
}
