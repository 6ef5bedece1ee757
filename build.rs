//! Passes the commit the crate is built from to the code as `KINSEG_GIT_COMMIT` (the report's provenance),
//! read from the checkout's `.git` files (see `src/git_head.rs`); "unknown" outside a git checkout.

#[path = "src/git_head.rs"]
mod git_head;

fn main() {
    let root = std::path::PathBuf::from(std::env::var_os("CARGO_MANIFEST_DIR").unwrap_or_default());
    let commit = match git_head::git_dir(&root) {
        Some(dir) => {
            for path in git_head::watched_files(&dir) {
                println!("cargo:rerun-if-changed={}", path.display());
            }
            git_head::head_commit(&dir)
        }
        None => None,
    };
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src/git_head.rs");
    println!(
        "cargo:rustc-env=KINSEG_GIT_COMMIT={}",
        commit.as_deref().unwrap_or("unknown")
    );
}
