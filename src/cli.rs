use clap::{Parser, Subcommand};

#[derive(Parser, Debug)]
#[command(name = "atoc", version, about = "Agent-Target Optimized Coordination")]
struct Cli {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Print the DDR model's RK4 step bound (6.1.10).
    Model,
}

pub fn run() -> anyhow::Result<()> {
    let cli = Cli::parse();
    match cli.cmd {
        Cmd::Model => {
            let m = atoc_control::DdrModel::thesis();
            println!("max stable RK4 step: {:.5} s", m.max_stable_step_s());
        }
    }
    Ok(())
}
