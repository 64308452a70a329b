//! Every command of orthotact, libtorch linked; `orthotact` starts it for the commands that
//! need it (`cli::needs_full`).
fn main() -> std::process::ExitCode {
    orthotact::cli::main()
}
