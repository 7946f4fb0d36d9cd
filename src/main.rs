fn main() -> std::process::ExitCode {
    terrasweep::cli::main()
}
