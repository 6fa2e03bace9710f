//! The files of `hwirl bench-scale`: the cost curve computed by
//! [`bench_scale`](crate::eval::bench_scale), written as `scale.csv`, `scale.json` and
//! (with the `plots` feature) `scale.svg`.

use std::path::Path;

use crate::eval::{SCALE_CSV_HEADER, ScaleReport};
use crate::io::files::{write_atomically, write_json_atomically};

impl ScaleReport {
    /// Write `scale.csv`, `scale.json` and (with the `plots` feature) `scale.svg` into
    /// `dir`, each atomically.
    ///
    /// # Errors
    /// The first file that cannot be written.
    pub fn write(&self, dir: &Path) -> std::io::Result<()> {
        write_atomically(&dir.join("scale.csv"), |w| {
            writeln!(w, "{SCALE_CSV_HEADER}")?;
            for r in &self.rows {
                writeln!(
                    w,
                    "{},{},{},{},{},{},{},{},{}",
                    r.states,
                    r.actions,
                    r.transitions,
                    r.method,
                    r.gamma,
                    r.sweeps,
                    r.seconds,
                    r.seconds_per_sweep,
                    r.peak_bytes
                )?;
            }
            Ok(())
        })?;
        write_json_atomically(&dir.join("scale.json"), self)?;
        #[cfg(feature = "plots")]
        {
            let svg = super::figures::scale_figure(self).map_err(std::io::Error::other)?;
            write_atomically(&dir.join("scale.svg"), |w| w.write_all(svg.as_bytes()))?;
        }
        Ok(())
    }
}
