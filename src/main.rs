//! `orthotact`: the core's own commands, without libtorch; every other command goes to
//! `orthotact-full` (`orthotact_core::commands::main_light`).
fn main() -> std::process::ExitCode {
    orthotact_core::commands::main_light()
}
