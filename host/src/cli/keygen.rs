//! Signing keys (`hwirl keygen`).

use super::prelude::*;

#[derive(Debug, Args)]
pub(crate) struct KeygenArgs {
    /// Directory for `hwirl.key` (secret, PKCS#8 PEM) and `hwirl.pub` (public,
    /// SubjectPublicKeyInfo PEM: what `imgtool getpub -k` and `hwirl-fw --pubkey` read);
    /// created if missing.
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
}

/// Run the command.
pub(crate) fn run(args: KeygenArgs, out: &mut dyn Write) -> Result<()> {
    let pair = crate::image::keygen(&args.out)?;
    writeln!(
        out,
        "wrote {} (secret, PKCS#8 PEM, mode 0600) and {} (public, PEM)",
        pair.secret_path.display(),
        pair.public_path.display()
    )?;
    writeln!(
        out,
        "public key: {}",
        crate::image::public_key_hex(&pair.public_key)
    )?;
    Ok(())
}
