//! The highway as an MDP folder (`hwirl export-mdp`).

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
    /// The experiment's master seed the demonstrations come from (as `reproduce --seed`;
    /// default: the configuration's `seed`, 1 without one).
    #[arg(long)]
    seed: Option<u64>,
    /// `--config`, `--set`, `--gamma`: the traffic model and the demonstrations' steps and
    /// noise apply.
    #[command(flatten)]
    settings: super::settings::SettingsArgs,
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
    use super::settings::flag;
    let config = args.settings.load([flag("--seed", "seed", args.seed)])?;
    let styles = args.demo_style.map_or_else(Vec::new, |l| l.0);
    // Written as a set: all files or none.
    let set = crate::io::output_set::OutputSet::begin(&args.out, &[])?;
    crate::experiment::export_highway(&config, &styles, set.dir())?;
    crate::config::write_config(set.dir(), &config)?;
    set.commit(&[])?;
    writeln!(
        out,
        "wrote {}: transitions.csv, start.csv, features.csv, config.toml{}",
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
