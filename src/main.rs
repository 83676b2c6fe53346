fn main() -> anyhow::Result<()> {
    atoc::cli::run()
}
