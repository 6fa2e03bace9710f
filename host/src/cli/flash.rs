//! Flashing an image to the firmware (`hwirl flash`).

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct FlashArgs {
    /// The image file.
    #[arg(value_name = "FILE.hwi")]
    image: PathBuf,
    /// The firmware's SMP UDP address (loopback only).
    #[arg(long, value_name = "ADDR:PORT", required_unless_present = "serial")]
    udp: Option<std::net::SocketAddr>,
    /// The firmware's SMP serial port (e.g. the pty `hwirl-fw serve --serial-pty` prints).
    #[arg(long, value_name = "DEVICE", conflicts_with = "udp")]
    serial: Option<PathBuf>,
    /// How long to wait for each answer, in milliseconds.
    #[arg(long, default_value_t = 1000, value_name = "MS")]
    timeout_ms: u64,
    /// Retries of each exchange after its first try (lost, damaged or unanswered) before
    /// giving up.
    #[arg(long, default_value_t = 16, value_name = "N")]
    retries: u32,
    /// How long to keep retrying an upload the firmware answers busy (another client's
    /// upload session, which MCUmgr closes after 10 s idle; the flash-wear budget), in
    /// seconds; 0: give up at once.
    #[arg(long, default_value_t = 15.0, value_name = "S", value_parser = parse_seconds)]
    busy_wait: f64,
}

fn parse_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=3600.0).contains(&v) => Ok(v),
        _ => Err(format!("{s}: seconds from 0 to 3600")),
    }
}

/// Run the command.
pub(crate) fn run(args: FlashArgs, out: &mut dyn Write) -> Result<()> {
    let bytes = crate::image::read_image_file(&args.image)?;
    // Refuse what is not an image before talking to the vehicle (the firmware checks the
    // signature against its own key).
    let image = crate::core::image::ValidImage::validate_unauthenticated(&bytes)
        .map_err(|e| anyhow::anyhow!("{}: image check failed: {e}", args.image.display()))?;
    let (style, sequence) = (
        image.contents().style_name().to_owned(),
        image.contents().sequence(),
    );
    let target = match (args.udp, args.serial) {
        (Some(addr), _) => crate::flash::Target::Udp(addr),
        (None, Some(path)) => crate::flash::Target::Serial(path),
        (None, None) => anyhow::bail!("give --udp ADDR:PORT or --serial DEVICE"),
    };
    let bar = indicatif::ProgressBar::new(bytes.len() as u64).with_style(
        indicatif::ProgressStyle::with_template(
            "{msg} [{bar:40}] {bytes}/{total_bytes} ({bytes_per_sec})",
        )
        .expect("valid template")
        .progress_chars("=> "),
    );
    bar.set_message(format!("flashing {}", args.image.display()));
    let options = crate::flash::FlashConfig::default()
        .with_timeout(std::time::Duration::from_millis(args.timeout_ms.max(1)))
        .with_retries(args.retries)
        .with_busy_wait(std::time::Duration::from_secs_f64(args.busy_wait));
    let report = crate::flash::flash(&target, &bytes, &options, &mut |done, total| {
        bar.set_length(total);
        bar.set_position(done);
    });
    bar.finish_and_clear();
    let report = report.with_context(|| format!("flashing {}", args.image.display()))?;
    let resumed = if report.resumed_at > 0 {
        format!(", resumed at byte {}", report.resumed_at)
    } else {
        String::new()
    };
    let mut waits = String::new();
    if !report.busy.is_zero() {
        waits += &format!(
            ", waited {:.1} s for the firmware to stop answering busy",
            report.busy.as_secs_f64()
        );
    }
    if report.min_chunk < report.first_chunk {
        waits += &format!(
            ", chunks shrank from {} to {} bytes on the lossy line",
            report.first_chunk, report.min_chunk
        );
    }
    let n = report.retransmissions;
    writeln!(
        out,
        "sent {} over {target}: {} bytes, style {style}, sequence {sequence}{resumed}, {n} {}{waits}",
        args.image.display(),
        bytes.len(),
        crate::flash::plural(n, "retransmission", "retransmissions"),
    )?;
    match report.active() {
        Some(s) => writeln!(
            out,
            "running: version {}, hash {}{}",
            s.version,
            crate::image::hex(&s.hash),
            if s.confirmed {
                ", confirmed"
            } else {
                ", testing"
            }
        )?,
        None => writeln!(out, "running: no image (the firmware drives its fallback)")?,
    }
    Ok(())
}
