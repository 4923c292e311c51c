// Link with an rpath to the interpreter PYO3_PYTHON names (the venv's pyenv CPython),
// so the binary does not pick up Debian's libpython3.11 and its stdlib at run time.
fn main() {
    pyo3_build_config::add_libpython_rpath_link_args();
}
