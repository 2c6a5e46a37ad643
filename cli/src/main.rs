//! `lsmdp`: the command users run. A thin shell over [`cli::app`].

fn main() -> std::process::ExitCode {
    cli::app::main()
}
