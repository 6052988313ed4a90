//! The `exobench` command line: parses, dispatches to the command's module
//! under `src/cli/`, and maps the outcome to the exit status: 0 done, 1 an
//! error (or files that failed), 2 a usage error (clap's or the
//! library's), 3 a batch in which some trials failed.

mod cli;

use std::process::ExitCode;

fn main() -> ExitCode {
    // A ROS 2 session's guardian is this program started again by it.
    if let Some(code) = exobench::transport::ros2::guardian::serve_if_asked() {
        return ExitCode::from(code as u8);
    }
    match cli::run(cli::parse()) {
        Ok(cli::Outcome::Ok) => ExitCode::SUCCESS,
        Ok(cli::Outcome::Failed) => ExitCode::from(1),
        Ok(cli::Outcome::PartlyFailed) => ExitCode::from(exobench::batch::SOME_FAILED),
        Err(e) => {
            eprintln!("error: {}", report(&e));
            // The library's usage errors (a transport that does not exist,
            // options that do not go together) exit as clap's do.
            let usage = e
                .downcast_ref::<exobench::Error>()
                .is_some_and(|x| x.kind() == exobench::error::ErrorKind::Usage);
            ExitCode::from(if usage { 2 } else { 1 })
        }
    }
}

/// The error and its causes on one line, each cause once: the library's
/// messages already end with the operating system's error they wrap, which
/// `{:#}` would print a second time.
fn report(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if out.ends_with(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}
