//! placeholder, replaced below
#[derive(clap::Args)]
pub struct RouteEvalSettings {}
pub fn run(_s: &RouteEvalSettings) -> anyhow::Result<()> {
    anyhow::bail!("todo")
}
