//! Operator keys, validity windows, key updates, and `verify`: what the aircraft would say.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use ckmfly_firmware::boot::{self, SecurityState};
use ckmfly_mission::config::SigningConfig;
use ckmfly_package::signing;
use ckmfly_shared::keyupdate::KeyAction;

/// The validity window of the packages a command signs.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ValidityArgs {
    /// How long signed packages may fly (`6h`, `90m`, `2days`) [default: the mission file's
    /// `[signing] valid_for`, else 6h].
    #[arg(long)]
    pub valid_for: Option<String>,
    /// When their window starts, RFC 3339 UTC (`2026-12-21T06:00:00Z`) [default: now].
    #[arg(long)]
    pub valid_from: Option<String>,
}

impl ValidityArgs {
    /// Puts the flags given over the mission file's.
    pub fn apply(&self, signing: &mut SigningConfig) {
        if let Some(v) = &self.valid_for {
            signing.valid_for = Some(v.clone());
        }
        if let Some(v) = &self.valid_from {
            signing.valid_from = Some(v.clone());
        }
    }

    /// The flags given without a key to sign with: a mistake worth naming.
    pub fn given(&self) -> bool {
        self.valid_for.is_some() || self.valid_from.is_some()
    }

    /// Signing with `key` and this window.
    pub fn signing(&self, key: &Path) -> SigningConfig {
        let mut signing = SigningConfig::with_key(key.to_path_buf());
        self.apply(&mut signing);
        signing
    }
}

/// Puts `--sign-key` and the window flags over the mission file's `[signing]`, and checks the
/// window before anything is planned.
pub fn apply_signing(
    config: &mut ckmfly_mission::config::PlanConfig,
    sign_key: Option<&Path>,
    validity: &ValidityArgs,
) -> anyhow::Result<()> {
    if let Some(key) = sign_key {
        config.signing = Some(SigningConfig::with_key(key.to_path_buf()));
    }
    match &mut config.signing {
        Some(signing) => {
            validity.apply(signing);
            signing.validity()?;
        }
        None if validity.given() => {
            bail!("--valid-for and --valid-from need a key: --sign-key or [signing] key")
        }
        None => {}
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct KeygenArgs {
    /// Secret key to write (PKCS#8 PEM, owner-only); the public half goes beside it as `.pub`,
    /// its sequence counter as `.counter`.
    #[arg(long, default_value = "operator.key")]
    out: PathBuf,
    /// Replace an existing key pair and counter.
    #[arg(long)]
    force: bool,
    /// First sequence number the new key signs with (a new fleet: 1).
    #[arg(long, default_value_t = 1, conflicts_with = "continue_from")]
    first_sequence: u64,
    /// Key rotation: the new key replaces this one. The old key signs a key update that makes
    /// its aircraft trust the new key (written beside the new key as `NAME.trust.bin`, to flash
    /// into their key-update slot), the new key's counter goes on from the old one's, and the
    /// old key signs nothing more. Retire it afterwards: `ckmfly key-update --sign-key NEW
    /// --retire OLD.pub`.
    #[arg(long)]
    continue_from: Option<PathBuf>,
}

pub fn keygen(args: KeygenArgs) -> anyhow::Result<()> {
    let (key, rotation) = match &args.continue_from {
        Some(old) => {
            let record = args.out.with_extension("trust.bin");
            let (key, update) = signing::rotate(old, &args.out, &record, args.force)?;
            (key, Some((old, record, update)))
        }
        None => {
            if args.first_sequence == 0 {
                bail!("--first-sequence 0: numbers start at 1");
            }
            let key = signing::generate()?;
            signing::write_key_pair(&key, &args.out, args.force, args.first_sequence)?;
            (key, None)
        }
    };
    let public = signing::public_key_path(&args.out);
    let public_key = key.verifying_key().to_bytes();
    println!(
        "wrote {} (secret: keep it off the aircraft), {} (build the boot stage to trust it: \
         CKMFLY_TRUSTED_KEYS={}) and {} (next sequence number {})\npublic key {}",
        args.out.display(),
        public.display(),
        public.display(),
        signing::counter_path(&args.out).display(),
        signing::peek_counter(&args.out, &public_key)?,
        ckmfly_mission::plan::hex(&public_key)
    );
    if let Some((old, record, update)) = rotation {
        println!(
            "wrote {}: {} trusts the new key (sequence {}); flash it into each aircraft's \
             key-update slot, then retire the old key with `ckmfly key-update --sign-key {} \
             --retire {}`. {} signs nothing more.",
            record.display(),
            old.display(),
            update.sequence,
            args.out.display(),
            signing::public_key_path(old).display(),
            old.display()
        );
    }
    Ok(())
}

#[derive(clap::Args)]
pub struct KeyUpdateArgs {
    /// A key the aircraft trusts now, to sign the update with (its counter numbers it).
    #[arg(long)]
    sign_key: PathBuf,
    /// Public key to trust from now on.
    #[arg(long, conflicts_with = "retire", required_unless_present = "retire")]
    trust: Option<PathBuf>,
    /// Public key to retire: its packages are refused from now on.
    #[arg(long)]
    retire: Option<PathBuf>,
    /// Record to write (148 bytes, flashed into the key-update slot).
    #[arg(long, default_value = "key-update.bin")]
    out: PathBuf,
    /// Replace an existing record file.
    #[arg(long)]
    force: bool,
}

pub fn key_update(args: KeyUpdateArgs) -> anyhow::Result<()> {
    let (action, subject_path) = match (&args.trust, &args.retire) {
        (Some(path), None) => (KeyAction::Trust, path),
        (None, Some(path)) => (KeyAction::Retire, path),
        _ => bail!("give exactly one of --trust and --retire"),
    };
    let subject = signing::read_public_key(subject_path)?;
    if args.out.exists() && !args.force {
        bail!("{} exists; pass --force to replace it", args.out.display());
    }
    // Any window will do: a key update carries none, only a number.
    let signer = signing::Signer::open(
        &args.sign_key,
        signing::window(None, signing::DEFAULT_VALID_FOR)?,
    )?;
    if action == KeyAction::Trust && subject == signer.public_key() {
        bail!(
            "{} is the signing key itself: it is trusted already",
            subject_path.display()
        );
    }
    let update = signer.key_update(action, &subject)?;
    ckmfly_radio::files::write_atomic(&args.out, &update.to_bytes())?;
    println!(
        "wrote {}: {} {} (sequence {}, signed by {})",
        args.out.display(),
        match action {
            KeyAction::Trust => "trust",
            KeyAction::Retire => "retire",
        },
        ckmfly_mission::plan::hex(&subject),
        update.sequence,
        ckmfly_mission::plan::hex(&signer.public_key())
    );
    Ok(())
}

#[derive(clap::Args)]
pub struct VerifyArgs {
    /// Package file (`package.bin`, signed).
    package: PathBuf,
    /// Public keys the aircraft's boot stage was built with, `:`-separated (a blank aircraft
    /// trusts these; one with a record trusts what its record says).
    #[arg(long, value_delimiter = ':', required = true)]
    trusted_keys: Vec<PathBuf>,
    /// Keys a key update retired, `:`-separated (without --record-flash).
    #[arg(long, value_delimiter = ':')]
    retired_keys: Vec<PathBuf>,
    /// Highest sequence number the aircraft accepted (without --record-flash).
    #[arg(long, default_value_t = 0)]
    highest_sequence: u64,
    /// The aircraft's security record: the file behind its record flash (`ckmfly-hil
    /// --record-flash`), read as its boot stage reads it.
    #[arg(long, conflicts_with_all = ["retired_keys", "highest_sequence"])]
    record_flash: Option<PathBuf>,
    /// A key-update record flashed beside the package.
    #[arg(long)]
    key_update: Option<PathBuf>,
    /// GNSS time at take-off: RFC 3339 UTC or `now`.
    #[arg(long, default_value = "now")]
    time: String,
}

/// Says what the boot stage would: the same checks, in the same order, through the same code
/// (`ckmfly_firmware::boot`). Fails, naming the refusal as the aircraft does, when it would
/// stay on the ground.
pub fn verify(args: VerifyArgs) -> anyhow::Result<()> {
    let read_keys = |paths: &[PathBuf]| -> anyhow::Result<Vec<[u8; 32]>> {
        Ok(paths
            .iter()
            .map(|p| signing::read_public_key(p))
            .collect::<Result<_, _>>()?)
    };
    let built_in = read_keys(&args.trusted_keys)?;
    let mut state = match &args.record_flash {
        Some(file) => ckmfly_hil::qemu::read_record_flash(file, &built_in)?.state,
        None => SecurityState::with_keys(
            &built_in,
            &read_keys(&args.retired_keys)?,
            args.highest_sequence,
        )
        .context("--trusted-keys: one to four keys; --retired-keys: at most four")?,
    };
    println!(
        "aircraft: {} trusted key(s), {} retired, highest sequence accepted {}",
        state.trusted().len(),
        state.retired().len(),
        state.highest_sequence()
    );
    let refuse = |code: &str, why: String| -> anyhow::Result<()> {
        println!("the aircraft would stay on the ground: error={code} ({why})");
        bail!("refused: error={code}")
    };
    if let Some(path) = &args.key_update {
        let bytes = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
        match boot::apply_key_update(&state, &bytes) {
            Ok(next) => {
                println!(
                    "key update {}: applied (now {} trusted, {} retired, highest {})",
                    path.display(),
                    next.trusted().len(),
                    next.retired().len(),
                    next.highest_sequence()
                );
                state = next;
            }
            Err(boot::KeyUpdateError::Stale) => {
                println!("key update {}: already applied (stale)", path.display())
            }
            Err(e) => return refuse(e.code(), e.to_string()),
        }
    }
    let bytes = std::fs::read(&args.package)
        .with_context(|| format!("reading {}", args.package.display()))?;
    if args
        .package
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("hex"))
    {
        bail!(
            "{}: give the package.bin beside it (verify reads the package's bytes, not Intel HEX)",
            args.package.display()
        );
    }
    let admitted = match boot::admit(&bytes, &state, false) {
        Ok(admitted) => admitted,
        Err(e) => return refuse(e.code(), e.to_string()),
    };
    let now_s = match args.time.as_str() {
        "now" => std::time::SystemTime::now(),
        text => signing::parse_valid_from(text).context("--time")?,
    }
    .duration_since(std::time::UNIX_EPOCH)?
    .as_secs();
    if let Some(stamp) = admitted.verified.stamp {
        println!(
            "signature good, by {}; sequence {}; valid {} to {}",
            ckmfly_mission::plan::hex(&admitted.verified.signer.unwrap_or_default()),
            stamp.sequence,
            signing::utc(stamp.validity.not_before_s),
            signing::utc(stamp.validity.not_after_s)
        );
    }
    if let Err(e) = admitted.check_time(now_s) {
        return refuse(e.code(), format!("{e}; GNSS time {}", signing::utc(now_s)));
    }
    // What the package itself holds, by the parser the flight image runs on what the boot
    // stage verified (the signature is not checked a second time).
    let verified = bytes
        .get(..admitted.verified.package_len)
        .unwrap_or_default();
    let package = ckmfly_firmware::parse_slot(verified).map_err(|e| anyhow::anyhow!("{e}"))?;
    println!(
        "the aircraft would fly it: {} UAV(s), payload CRC-32 {:08x}; record written with \
         highest sequence {}",
        package.payload().mission.uavs.len(),
        package.header().payload_crc,
        admitted.state_after(&state).highest_sequence()
    );
    Ok(())
}
