//! The README's generated figures: a block between `<!-- NAME:begin -->` and `<!-- NAME:end -->`
//! that a test computes from a run that repeats bit for bit. The test fails when the README's
//! block is not what the run gives; with `AMB_HIL_BLESS=1` (`hil/readme-figures`) it writes it.

use std::path::Path;

/// Compares (or, blessing, writes) the README's block `name` with `want`.
pub fn check_or_bless(name: &str, want: &str) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("README.md");
    let readme = std::fs::read_to_string(&path).unwrap();
    let (begin, end) = (
        format!("<!-- {name}:begin -->\n"),
        format!("<!-- {name}:end -->"),
    );
    let from = readme
        .find(&begin)
        .unwrap_or_else(|| panic!("README.md has no `{name}` markers"))
        + begin.len();
    let to = readme[from..].find(&end).unwrap() + from;
    if std::env::var("AMB_HIL_BLESS").is_ok_and(|v| v == "1") {
        std::fs::write(&path, format!("{}{want}{}", &readme[..from], &readme[to..])).unwrap();
        return;
    }
    assert!(
        readme[from..to] == *want,
        "README.md's `{name}` figures are stale; run hil/readme-figures. Now:\n{want}"
    );
}
