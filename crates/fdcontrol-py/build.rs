//! When `cargo test` links this crate against libpython (maturin's wheel builds do not),
//! record the interpreter's library directory as rpath, so the test binary loads the same
//! libpython, with the same site-packages, as the `python3` that pyo3 was configured for.
fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
}
