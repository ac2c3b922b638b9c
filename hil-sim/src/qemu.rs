//! Runs the Cortex-M4 images under QEMU and checks them against the host run.
//!
//! The machine boots as an aircraft does: the boot stage from reset (`target-m4/src/bin/boot.rs`:
//! signature, sequence number against the security record, validity window against GNSS time,
//! record write), then the flight image it starts. The replay flight image embeds a recorded
//! scenario, replays its sensor records through the firmware controller, compares each command
//! record with the host's, and prints `CKMFLY key=value` lines over semihosting. Instruction
//! counts come from SysTick, which under `-icount shift=0` advances deterministically; the
//! images calibrate instructions per SysTick tick on a loop of known length.
//!
//! The security record lives in the machine's PSRAM, backed by a file ([`Machine::record_flash`])
//! that outlives QEMU as flash outlives a power cycle: one file is one aircraft.

use std::collections::BTreeMap;
use std::fmt;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use object::{Object, ObjectSection};
use serde::{Deserialize, Serialize};

use crate::error::HilError;
use crate::trace::commands_crc32;
use ckmfly_types::file::{FileAction, FileResult};

/// Limits kept in the repository (`ci/budgets.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Budgets {
    /// `.text` of the minimal flight image (`--features size-probe`) (bytes).
    pub text_bytes_max: u64,
    /// `.data + .bss` of the minimal flight image (bytes).
    pub static_ram_bytes_max: u64,
    /// Worst control step with the actor (instructions).
    pub actor_step_instructions_max: u64,
    /// One 12-64-64-2 inference (instructions).
    pub inference_instructions_max: u64,
    /// Deepest stack use of the replay run's flight loop (bytes; painted-stack measurement).
    pub stack_bytes_max: u64,
    /// `.text` of the boot stage, Ed25519 verifier included (bytes).
    pub boot_text_bytes_max: u64,
    /// The boot stage from reset to the flight image: record read, signature check, record
    /// write (instructions; the wait for GNSS time not counted).
    pub boot_instructions_max: u64,
    /// Deepest stack use of the boot stage (bytes).
    pub boot_stack_bytes_max: u64,
}

/// One boot of the emulated aircraft: what is flashed, what the receiver says, and the flash
/// that keeps the security record.
#[derive(Debug, Clone, Copy)]
pub struct Machine<'a> {
    /// Boot stage ELF (`ckmfly-boot`), started from reset.
    pub boot: &'a Path,
    /// Flight image ELF the boot stage starts (at `0x0002_0000`).
    pub flight: &'a Path,
    /// Package flashed into its slot: Intel HEX with its addresses, or raw bytes.
    pub package: &'a Path,
    /// Key-update record flashed into its slot (raw bytes), if any.
    pub key_update: Option<&'a Path>,
    /// File that backs the security record's flash; `None`: a blank aircraft that forgets.
    pub record_flash: Option<&'a Path>,
    /// GNSS time the receiver reports (Unix seconds); `None`: no fix.
    pub gnss_time_s: Option<u64>,
    /// Power lost after this many flash byte operations (a `power-cut-trials` boot stage).
    pub power_cut_after: Option<u32>,
}

/// What one QEMU run printed and how it ended.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Console {
    /// The images exited through semihosting with success.
    pub success: bool,
    /// What they printed.
    pub output: String,
}

impl Console {
    /// The `key=value` pairs of the `CKMFLY` lines (a later line's value wins).
    pub fn values(&self) -> BTreeMap<String, String> {
        parse_values(&self.output)
    }

    /// The value of the first `CKMFLY` line that has `key`.
    pub fn first(&self, key: &str) -> Option<u64> {
        pairs(&self.output)
            .find(|(k, _)| *k == key)
            .and_then(|(_, v)| v.parse().ok())
    }

    /// The refusal the boot stage or the flight image named, if any.
    pub fn error(&self) -> Option<String> {
        self.values().get("error").cloned()
    }
}

/// Runs the machine until the images exit (or `timeout`).
pub fn boot(machine: &Machine<'_>, timeout: Duration) -> Result<Console, HilError> {
    let flight_flash = FlashImage::of_elf(machine.flight)?;
    let mut qemu = Command::new("qemu-system-arm");
    match machine.record_flash {
        Some(file) => {
            let backend = format!(
                "memory-backend-file,id=record-flash,size=16M,mem-path={},share=on",
                file.display()
            );
            qemu.args(["-machine", "mps2-an386,memory-backend=record-flash"])
                .args(["-object", &backend]);
        }
        None => {
            qemu.args(["-machine", "mps2-an386"]);
        }
    }
    qemu.args(["-cpu", "cortex-m4", "-nographic", "-monitor", "none"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-icount", "shift=0", "-kernel"])
        .arg(machine.boot)
        .arg("-device")
        .arg(format!(
            "loader,file={},addr={:#x},force-raw=on",
            flight_flash.path.display(),
            flight_flash.address
        ))
        .arg("-device")
        .arg(loader_arg(machine.package, PACKAGE_SLOT_ADDRESS));
    if let Some(update) = machine.key_update {
        qemu.arg("-device")
            .arg(loader_arg(update, KEY_UPDATE_SLOT_ADDRESS));
    }
    for (address, value) in [
        (GNSS_TIME_ADDRESS, machine.gnss_time_s),
        (POWER_CUT_ADDRESS, machine.power_cut_after.map(u64::from)),
    ] {
        if let Some(value) = value {
            qemu.arg("-device")
                .arg(format!("loader,addr={address:#x},data={value},data-len=8"));
        }
    }
    run_qemu(qemu, timeout)
}

/// What the target run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetReport {
    /// Sizes of the replay image's ELF sections (bytes).
    pub sections: BTreeMap<String, u64>,
    /// Sizes of the minimal flight image's ELF sections (bytes).
    pub flight_sections: BTreeMap<String, u64>,
    /// Sizes of the boot stage's ELF sections (verifier included).
    pub boot_sections: BTreeMap<String, u64>,
    /// Key/value lines the images printed.
    pub values: BTreeMap<String, String>,
    /// CRC-32 of the host's command stream.
    pub host_crc32: u32,
    /// Budgets checked.
    pub budgets: Budgets,
    /// Failed checks.
    pub failures: Vec<String>,
}

impl TargetReport {
    /// All checks passed.
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

impl fmt::Display for TargetReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "minimal flight image sections (bytes; no verifier, the boot stage holds it):"
        )?;
        for (name, size) in &self.flight_sections {
            writeln!(f, "  {name:<14} {size}")?;
        }
        writeln!(f, "boot stage sections (bytes; Ed25519 verifier included):")?;
        for (name, size) in &self.boot_sections {
            writeln!(f, "  {name:<14} {size}")?;
        }
        writeln!(
            f,
            "replay image sections (bytes; .rodata holds the recorded scenario):"
        )?;
        for (name, size) in &self.sections {
            writeln!(f, "  {name:<14} {size}")?;
        }
        writeln!(f, "target values:")?;
        for (key, value) in &self.values {
            writeln!(f, "  {key:<28} {value}")?;
        }
        writeln!(f, "host command stream CRC-32: {:08x}", self.host_crc32)?;
        writeln!(f, "budgets: {:?}", self.budgets)?;
        if self.failures.is_empty() {
            write!(f, "target check: PASS")
        } else {
            write!(f, "target check: FAIL\n  {}", self.failures.join("\n  "))
        }
    }
}

/// `.text`, `.rodata`, `.data`, `.bss` sizes of the ELF file at `elf_path`.
pub fn section_sizes(elf_path: &Path) -> Result<BTreeMap<String, u64>, HilError> {
    let elf = ckmfly_types::file::read(elf_path)?;
    let file = object::File::parse(&*elf).map_err(|e| HilError::Elf {
        path: elf_path.to_path_buf(),
        why: format!("not an ELF image: {e}"),
    })?;
    let mut out = BTreeMap::new();
    for section in file.sections() {
        let name = section.name().unwrap_or("");
        if matches!(
            name,
            ".text" | ".rodata" | ".data" | ".bss" | ".vector_table"
        ) {
            out.insert(name.to_string(), section.size());
        }
    }
    Ok(out)
}

/// What a flashing tool writes of an ELF image: its loaded bytes below RAM, as one raw run
/// from the lowest address (gaps erased, 0xFF), in a temporary file removed on drop. (QEMU's
/// loader given the ELF itself would also "load" its RAM segments, which overlap the boot
/// stage's.)
struct FlashImage {
    path: std::path::PathBuf,
    address: u64,
}

impl FlashImage {
    fn of_elf(elf_path: &Path) -> Result<FlashImage, HilError> {
        use object::ObjectSegment;
        let elf = ckmfly_types::file::read(elf_path)?;
        let refuse = |why: String| HilError::Elf {
            path: elf_path.to_path_buf(),
            why,
        };
        let file =
            object::File::parse(&*elf).map_err(|e| refuse(format!("not an ELF image: {e}")))?;
        let mut runs = Vec::new();
        for segment in file.segments() {
            let data = segment
                .data()
                .map_err(|e| refuse(format!("segment data: {e}")))?;
            if !data.is_empty() && segment.address() < 0x2000_0000 {
                runs.push((segment.address(), data));
            }
        }
        let start = runs
            .iter()
            .map(|r| r.0)
            .min()
            .ok_or_else(|| refuse("nothing to flash".into()))?;
        let end = runs
            .iter()
            .map(|(a, d)| a + d.len() as u64)
            .max()
            .unwrap_or(start);
        let mut bytes = vec![0xFF; (end - start) as usize];
        for (address, data) in runs {
            let at = (address - start) as usize;
            bytes[at..at + data.len()].copy_from_slice(data);
        }
        let path = std::env::temp_dir().join(format!(
            "ckmfly-flash-{}-{}.bin",
            std::process::id(),
            FLASH_IMAGES.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
        ));
        std::fs::write(&path, bytes).file(FileAction::Writing, &path)?;
        Ok(FlashImage {
            path,
            address: start,
        })
    }
}

impl Drop for FlashImage {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

static FLASH_IMAGES: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Flash address of the package slot in `target-m4/flight-memory.x` (region PACKAGE).
pub const PACKAGE_SLOT_ADDRESS: u32 = 0x0030_0000;
/// Flash address of the key-update slot (`target-m4/boot-memory.x`, region KEY_UPDATE).
pub const KEY_UPDATE_SLOT_ADDRESS: u32 = 0x0001_8000;
/// GNSS time mailbox in RAM (`target-m4/src/lib.rs`).
pub const GNSS_TIME_ADDRESS: u32 = 0x2000_0000;
/// Power-cut trial mailbox in RAM (`target-m4/src/lib.rs`).
pub const POWER_CUT_ADDRESS: u32 = 0x2000_0008;

/// QEMU's generic-loader argument that flashes `file` at `address`, as a flashing tool would:
/// an Intel HEX file carries its own addresses, a raw file goes to `address`.
fn loader_arg(file: &Path, address: u32) -> String {
    let is_hex = file
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("hex"));
    if is_hex {
        format!("loader,file={}", file.display())
    } else {
        format!(
            "loader,file={},addr={address:#x},force-raw=on",
            file.display()
        )
    }
}

fn run_qemu(mut qemu: Command, timeout: Duration) -> Result<Console, HilError> {
    let mut child = qemu
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .map_err(|e| {
            HilError::Qemu(format!(
                "starting qemu-system-arm (Debian package qemu-system-arm): {e}"
            ))
        })?;
    let qemu_error = |what: &str, e: std::io::Error| HilError::Qemu(format!("{what}: {e}"));
    let start = Instant::now();
    loop {
        if let Some(status) = child
            .try_wait()
            .map_err(|e| qemu_error("waiting for qemu", e))?
        {
            let mut output = String::new();
            if let Some(mut stdout) = child.stdout.take() {
                stdout
                    .read_to_string(&mut output)
                    .map_err(|e| qemu_error("reading qemu's stdout", e))?;
            }
            let mut err = String::new();
            if let Some(mut stderr) = child.stderr.take() {
                stderr
                    .read_to_string(&mut err)
                    .map_err(|e| qemu_error("reading qemu's stderr", e))?;
            }
            // Semihosting's failure exit is 1, after the image printed why; anything else is
            // QEMU itself failing (it exits 1 too when it cannot start).
            let printed = output.contains("CKMFLY ");
            if !status.success() && (status.code() != Some(1) || !printed) {
                return Err(HilError::Qemu(format!(
                    "qemu exited with {status}: {err}\n{output}"
                )));
            }
            return Ok(Console {
                success: status.success(),
                output,
            });
        }
        if start.elapsed() > timeout {
            child.kill().ok();
            return Err(HilError::Qemu(format!(
                "qemu did not finish within {} s",
                timeout.as_secs()
            )));
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// The `key=value` pairs of the `CKMFLY` lines, in the order printed.
fn pairs(output: &str) -> impl Iterator<Item = (&str, &str)> {
    output
        .lines()
        .filter_map(|line| line.strip_prefix("CKMFLY "))
        .flat_map(|rest| rest.split_whitespace())
        .filter_map(|kv| kv.split_once('='))
}

fn parse_values(output: &str) -> BTreeMap<String, String> {
    pairs(output)
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// What the replay image reported against the host's recording: completion, tick count, no
/// mismatched command, the commands' CRC.
fn replay_failures(
    values: &BTreeMap<String, String>,
    output: &str,
    host_ticks: usize,
    host_crc32: u32,
) -> Vec<String> {
    let mut failures = Vec::new();
    let get = |key: &str| values.get(key).and_then(|v| v.parse::<u64>().ok());
    if values.get("done").map(String::as_str) != Some("1") {
        failures.push(format!(
            "image did not report completion; output:\n{output}"
        ));
    }
    if get("ticks") != Some(host_ticks as u64) {
        failures.push(format!(
            "ticks: target {:?}, host {host_ticks}",
            values.get("ticks")
        ));
    }
    if get("mismatches") != Some(0) {
        failures.push(format!(
            "command mismatches: {:?} (first at tick {:?})",
            values.get("mismatches"),
            values.get("first_mismatch")
        ));
    }
    if values.get("crc32").map(|v| v.to_lowercase()) != Some(format!("{host_crc32:08x}")) {
        failures.push(format!(
            "command CRC: target {:?}, host {host_crc32:08x}",
            values.get("crc32")
        ));
    }
    failures
}

/// Boots the machine (boot stage, then `machine.flight`, the replay image) and checks: every
/// command identical to the host's (count, per-tick compare, CRC), the minimal flight image's
/// `.text` and static RAM, the boot stage's `.text`, instructions and stack, instructions per
/// actor step and per inference, all within budget.
pub fn check(
    machine: &Machine<'_>,
    size_probe: &Path,
    scenario: &Path,
    budgets_path: &Path,
    timeout_s: u64,
) -> Result<TargetReport, HilError> {
    let budgets: Budgets = ckmfly_types::file::read_json(budgets_path, "target budgets")?;
    let sections = section_sizes(machine.flight)?;
    let flight_sections = section_sizes(size_probe)?;
    let boot_sections = section_sizes(machine.boot)?;
    let commands = ckmfly_types::file::read(&scenario.join("commands.bin"))?;
    let host_crc32 = commands_crc32(&commands);
    let host_ticks = commands.len() / ckmfly_firmware::control::COMMAND_RECORD_LEN;
    let console = boot(machine, Duration::from_secs(timeout_s))?;
    let output = &console.output;
    let values = console.values();
    let mut failures = replay_failures(&values, output, host_ticks, host_crc32);
    let get = |key: &str| values.get(key).and_then(|v| v.parse::<u64>().ok());
    let ram = flight_sections.get(".data").copied().unwrap_or(0)
        + flight_sections.get(".bss").copied().unwrap_or(0);
    // Every size and measurement against its budget: (value, budget, what, unit).
    let limits = [
        (
            flight_sections.get(".text").copied(),
            budgets.text_bytes_max,
            ".text",
            " B",
        ),
        (Some(ram), budgets.static_ram_bytes_max, "static RAM", " B"),
        (
            boot_sections.get(".text").copied(),
            budgets.boot_text_bytes_max,
            "boot stage .text",
            " B",
        ),
        (
            get("actor_step_instr_max"),
            budgets.actor_step_instructions_max,
            "actor step instructions",
            "",
        ),
        (
            get("inference_instr"),
            budgets.inference_instructions_max,
            "inference instructions",
            "",
        ),
        (
            get("stack_high_water_bytes"),
            budgets.stack_bytes_max,
            "stack high-water mark",
            " B",
        ),
        (
            get("boot_instr"),
            budgets.boot_instructions_max,
            "boot stage instructions",
            "",
        ),
        (
            get("boot_stack_bytes"),
            budgets.boot_stack_bytes_max,
            "boot stage stack",
            " B",
        ),
    ];
    for (value, max, what, unit) in limits {
        if value.is_none_or(|v| v > max) {
            let shown = value.map_or_else(|| "missing".to_string(), |v| v.to_string());
            failures.push(format!("{what} {shown}{unit} > budget {max}{unit}"));
        }
    }
    if values.get("boot").map(String::as_str) != Some("ok") {
        failures.push(format!(
            "the boot stage did not start the flight image:\n{output}"
        ));
    }
    Ok(TargetReport {
        sections,
        flight_sections,
        boot_sections,
        values,
        host_crc32,
        budgets,
        failures,
    })
}

/// The security record as a host reads it from the file behind the record flash (slot A at
/// offset 0, slot B one sector later), with the boot stage's own rules; a blank flash reads as
/// the factory state of `built_in`, the keys the boot stage was built with.
pub fn read_record_flash(
    file: &Path,
    built_in: &[[u8; 32]],
) -> Result<ckmfly_firmware::boot::Stored, HilError> {
    use ckmfly_firmware::boot::{RECORD_LEN, RecordFlash, Slot};
    struct FileFlash(Vec<u8>);
    impl RecordFlash for FileFlash {
        fn read(&self, slot: Slot) -> [u8; RECORD_LEN] {
            let at = match slot {
                Slot::A => 0,
                Slot::B => RECORD_SECTOR_LEN,
            };
            let mut out = [0xFF; RECORD_LEN];
            if let Some(bytes) = self.0.get(at..at + RECORD_LEN) {
                out.copy_from_slice(bytes);
            }
            out
        }
        // The host only reads the record.
        fn erase(&mut self, _: Slot) {}
        fn program(&mut self, _: Slot, _: &[u8; RECORD_LEN]) {}
    }
    let bytes = match std::fs::read(file).file(FileAction::Reading, file) {
        Ok(bytes) => bytes,
        Err(e) if e.is_not_found() => Vec::new(),
        Err(e) => return Err(e.into()),
    };
    Ok(ckmfly_firmware::boot::load(&FileFlash(bytes), built_in))
}

/// Distance between the record's two slots in the record flash (`target-m4/src/lib.rs`).
pub const RECORD_SECTOR_LEN: usize = 0x1000;

/// One power-cut trial: power lost right after `after_ops` flash byte operations of the record
/// write (erase, then program), then the aircraft booted again on what the flash kept.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CutTrial {
    /// Round (one record write each: blank → slot A, then A → B, ...).
    pub round: usize,
    /// Byte operations (erase, then program) before the cut.
    pub after_ops: u32,
    /// The state the next boot read: `old`, `new`, or what else it was (a failure).
    pub recovered: &'static str,
}

/// What a boot prints of the record it read: generation and highest number.
type Printed = (Option<u64>, Option<u64>);

/// One cut: `flash` copied to `trial`'s record flash, `trial` booted with power lost after
/// `after_ops` byte operations, then booted again uncut; which record that boot read (the
/// `old` or `new` of `printed`), or why the cut says nothing.
fn cut_trial(
    trial: &Machine<'_>,
    flash: &Path,
    after_ops: u32,
    (old_printed, new_printed): (Printed, Printed),
    timeout: Duration,
) -> Result<&'static str, HilError> {
    let scratch = trial
        .record_flash
        .ok_or_else(|| HilError::Trial("a cut trial boots on a copy of the record flash".into()))?;
    copy_flash(flash, scratch)?;
    let cut = boot(
        &Machine {
            power_cut_after: Some(after_ops),
            ..*trial
        },
        timeout,
    )?;
    let was_cut = cut.first("power_cut") == Some(1);
    let again = boot(trial, timeout)?;
    let read = (
        again.first("record_generation"),
        again.first("highest_sequence"),
    );
    let flew = again.values().get("boot").map(String::as_str) == Some("ok");
    Ok(if !was_cut {
        "not cut (the write has fewer byte operations)"
    } else if !flew {
        "refused after the cut"
    } else if read == old_printed {
        "old"
    } else if read == new_printed {
        "new"
    } else {
        "neither"
    })
}

/// Power-cut trials of the security record's write, under QEMU on a file-backed flash kept
/// across restarts. For each package in `packages` (each numbered above the last) one round:
/// for every cut in `cuts`, a copy of the aircraft's flash is booted with `trial_boot` (a
/// `power-cut-trials` boot stage: the release stage's code plus the cut, and it stops where
/// the release stage would start the flight image) and loses power after that many byte
/// operations; it is then booted again, uncut, and must read the record before the write or
/// after it, never neither, and still let the package through. The round ends with a boot of
/// `machine` itself (release stage and flight image) on the aircraft's flash, so the next
/// round writes the other slot.
pub fn power_cut_trials(
    machine: &Machine<'_>,
    trial_boot: &Path,
    packages: &[std::path::PathBuf],
    cuts: &[u32],
    timeout: Duration,
) -> Result<Vec<CutTrial>, HilError> {
    let flash = machine
        .record_flash
        .ok_or_else(|| HilError::Trial("power-cut trials need a record flash file".into()))?;
    let scratch = flash.with_extension("trial");
    let mut trials = Vec::new();
    for (round, package) in packages.iter().enumerate() {
        let old = read_record_flash(flash, &[])?;
        // The state after an uncut write, on a copy.
        copy_flash(flash, &scratch)?;
        let uncut = boot(
            &Machine {
                boot: trial_boot,
                package,
                record_flash: Some(&scratch),
                ..*machine
            },
            timeout,
        )?;
        if uncut.values().get("boot").map(String::as_str) != Some("ok") {
            return Err(HilError::Trial(format!(
                "round {round}: {} does not boot uncut:\n{}",
                package.display(),
                uncut.output
            )));
        }
        let new = read_record_flash(&scratch, &[])?;
        if new.state.generation() != old.state.generation() + 1 {
            return Err(HilError::Trial(format!(
                "round {round}: the package's boot wrote no record (is its number above {}?)",
                old.state.highest_sequence()
            )));
        }
        // What a boot prints of the record it read: generation and highest number.
        let printed = |s: &ckmfly_firmware::boot::Stored| {
            (Some(s.state.generation()), Some(s.state.highest_sequence()))
        };
        let (old_printed, new_printed) = (printed(&old), printed(&new));
        let trial = Machine {
            boot: trial_boot,
            package,
            record_flash: Some(&scratch),
            ..*machine
        };
        for &after_ops in cuts {
            let recovered = cut_trial(
                &trial,
                flash,
                after_ops,
                (old_printed, new_printed),
                timeout,
            )?;
            trials.push(CutTrial {
                round,
                after_ops,
                recovered,
            });
        }
        // Advance the aircraft: the round's package boots uncut on the real flash.
        let advanced = boot(
            &Machine {
                package,
                ..*machine
            },
            timeout,
        )?;
        if !advanced.success {
            let output = &advanced.output;
            return Err(HilError::Trial(format!("round {round}: {output}")));
        }
    }
    let _ = std::fs::remove_file(&scratch);
    Ok(trials)
}

fn copy_flash(from: &Path, to: &Path) -> Result<(), HilError> {
    if from.exists() {
        std::fs::copy(from, to).file(FileAction::Writing, to)?;
    } else {
        let _ = std::fs::remove_file(to);
    }
    Ok(())
}
