//! `lsmdp`: the command users run. A thin shell over [`launch::cli`].

fn main() -> std::process::ExitCode {
    launch::cli::main()
}
