//! The highway as an MDP folder (`hwirl export-mdp`).

use hwirl::ExperimentConfig;

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct ExportMdpArgs {
    /// Output folder.
    #[arg(long)]
    out: PathBuf,
    /// Also write `demonstrations.csv` with one 1200-step episode per style and
    /// `episodes.csv` (`episode,style`) naming them: a style, a comma list
    /// (`LN,MN,RN`) or `all` (the 19 in Table 1 order). The episodes are the
    /// demonstrations `hwirl reproduce --seed SEED` records.
    #[arg(long, value_name = "STYLE[,STYLE...]|all", value_parser = parse_styles)]
    demo_style: Option<StyleList>,
    /// The experiment's master seed the demonstrations come from (as `reproduce --seed`).
    #[arg(long, default_value_t = ExperimentConfig::default().seed)]
    seed: u64,
}

/// The styles of `--demo-style`, in the order given.
#[derive(Debug, Clone)]
struct StyleList(Vec<Style>);

/// `all` or a comma list of styles.
fn parse_styles(s: &str) -> Result<StyleList, String> {
    if s.eq_ignore_ascii_case("all") {
        return Ok(StyleList(Style::ALL.to_vec()));
    }
    s.split(',')
        .map(|name| parse_style(name.trim()))
        .collect::<Result<_, _>>()
        .map(StyleList)
}

/// Run the command.
pub(crate) fn run(args: ExportMdpArgs, out: &mut dyn Write) -> Result<()> {
    let config = ExperimentConfig {
        seed: args.seed,
        ..ExperimentConfig::default()
    };
    let styles = args.demo_style.map_or_else(Vec::new, |l| l.0);
    hwirl::export_highway(&config, &styles, &args.out)?;
    writeln!(
        out,
        "wrote {}: transitions.csv, start.csv, features.csv{}",
        args.out.display(),
        if styles.is_empty() {
            String::new()
        } else {
            format!(
                ", demonstrations.csv ({} episode{}: {}), episodes.csv",
                styles.len(),
                if styles.len() == 1 { "" } else { "s" },
                styles
                    .iter()
                    .map(|s| s.name())
                    .collect::<Vec<_>>()
                    .join(",")
            )
        }
    )?;
    Ok(())
}
