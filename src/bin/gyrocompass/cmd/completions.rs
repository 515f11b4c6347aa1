//! `gyrocompass completions SHELL` and `gyrocompass manpage`: shell completions
//! (clap_complete) and the man page (clap_mangen), from the same command definition
//! as the parser, so they cannot drift from it.

use clap::{Args as ClapArgs, CommandFactory};

use crate::cli::Cli;
use crate::exit::*;

/// Arguments of `gyrocompass completions`.
#[derive(ClapArgs)]
pub struct Args {
    /// bash, zsh, fish, elvish or powershell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// Print the completion script for a shell on stdout.
pub fn run(a: Args) -> anyhow::Result<()> {
    let mut cmd = Cli::command();
    clap_complete::generate(a.shell, &mut cmd, "gyrocompass", &mut std::io::stdout());
    Ok(())
}

/// Arguments of `gyrocompass manpage`.
#[derive(ClapArgs)]
pub struct ManArgs {
    /// Write one page per subcommand (gyrocompass-measure.1, …) into this
    /// directory as well as gyrocompass.1; without it, gyrocompass.1 goes to stdout.
    #[arg(long, value_name = "DIR")]
    pub dir: Option<std::path::PathBuf>,
}

/// The man page(s), roff.
pub fn man(a: ManArgs) -> anyhow::Result<()> {
    let cmd = Cli::command();
    match a.dir {
        None => {
            let mut out = vec![];
            clap_mangen::Man::new(cmd).render(&mut out)?;
            crate::output::print_stdout(String::from_utf8_lossy(&out).trim_end());
            Ok(())
        }
        Some(d) => {
            std::fs::create_dir_all(&d)
                .map_err(|e| usage(format!("--dir {}: {e}", d.display())))?;
            clap_mangen::generate_to(cmd, &d)
                .map_err(|e| crate::exit::fail(Class::Output, format!("{}: {e}", d.display())))
        }
    }
}
