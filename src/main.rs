fn main() -> std::process::ExitCode {
    orthotact::cli::main()
}
