//! Runs the Cortex-M4 replay image under QEMU and checks it against the host run.
//!
//! The image (`target-m4/`) embeds a recorded scenario, replays its sensor records through the
//! firmware controller, compares each command record with the host's, and prints `CKMFLY key=value`
//! lines over semihosting. Instruction counts come from SysTick, which under `-icount shift=0`
//! advances deterministically; the image calibrates instructions per SysTick tick on a loop of
//! known length.

use std::collections::BTreeMap;
use std::fmt;
use std::io::Read;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use object::{Object, ObjectSection};
use serde::{Deserialize, Serialize};

use crate::trace::commands_crc32;

/// Limits kept in the repository (`ci/budgets.json`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
    /// `.text` of the release flight image, signature verifier included (bytes).
    pub signed_text_bytes_max: u64,
    /// One signature check of the flashed package at load (instructions).
    pub verify_instructions_max: u64,
    /// Deepest stack use of the signature check, from reset (bytes).
    pub verify_stack_bytes_max: u64,
}

/// What the target run measured.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetReport {
    /// Sizes of the replay image's ELF sections (bytes).
    pub sections: BTreeMap<String, u64>,
    /// Sizes of the minimal flight image's ELF sections (bytes).
    pub flight_sections: BTreeMap<String, u64>,
    /// Sizes of the release flight image's ELF sections (verifier included), when given.
    pub signed_flight_sections: Option<BTreeMap<String, u64>>,
    /// Key/value lines the image printed.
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
            "minimal flight image sections (bytes; development image, no verifier):"
        )?;
        for (name, size) in &self.flight_sections {
            writeln!(f, "  {name:<14} {size}")?;
        }
        if let Some(sections) = &self.signed_flight_sections {
            writeln!(
                f,
                "release flight image sections (bytes; Ed25519 verifier included):"
            )?;
            for (name, size) in sections {
                writeln!(f, "  {name:<14} {size}")?;
            }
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

/// `.text`, `.rodata`, `.data`, `.bss` sizes of an ELF file.
pub fn section_sizes(elf: &[u8]) -> anyhow::Result<BTreeMap<String, u64>> {
    let file = object::File::parse(elf).context("not an ELF image")?;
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

/// Flash address of the package slot in `target-m4/memory.x` (region PACKAGE).
pub const PACKAGE_SLOT_ADDRESS: u32 = 0x0030_0000;

/// QEMU's generic-loader argument that flashes `package` into the slot, as a flashing tool
/// would: an Intel HEX file carries its own addresses, a raw `.bin` goes to the slot address.
fn loader_arg(package: &Path) -> String {
    let is_hex = package
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("hex"));
    if is_hex {
        format!("loader,file={}", package.display())
    } else {
        format!(
            "loader,file={},addr={PACKAGE_SLOT_ADDRESS:#x},force-raw=on",
            package.display()
        )
    }
}

fn run_qemu(image: &Path, package: &Path, timeout: Duration) -> anyhow::Result<String> {
    let mut child = Command::new("qemu-system-arm")
        .args([
            "-machine",
            "mps2-an386",
            "-cpu",
            "cortex-m4",
            "-nographic",
            "-monitor",
            "none",
        ])
        .args([
            "-semihosting-config",
            "enable=on,target=native",
            "-icount",
            "shift=0",
            "-kernel",
        ])
        .arg(image)
        .arg("-device")
        .arg(loader_arg(package))
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .context("starting qemu-system-arm (Debian package qemu-system-arm)")?;
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait()? {
            let mut out = String::new();
            child
                .stdout
                .take()
                .context("qemu stdout")?
                .read_to_string(&mut out)?;
            let mut err = String::new();
            child
                .stderr
                .take()
                .context("qemu stderr")?
                .read_to_string(&mut err)?;
            if !status.success() {
                bail!("qemu exited with {status}: {err}\n{out}");
            }
            return Ok(out);
        }
        if start.elapsed() > timeout {
            child.kill().ok();
            bail!("qemu did not finish within {} s", timeout.as_secs());
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn parse_values(output: &str) -> BTreeMap<String, String> {
    output
        .lines()
        .filter_map(|line| line.strip_prefix("CKMFLY "))
        .flat_map(|rest| rest.split_whitespace())
        .filter_map(|kv| kv.split_once('='))
        .map(|(k, v)| (k.to_string(), v.to_string()))
        .collect()
}

/// Runs the image and checks: every command identical to the host's (count, per-tick compare,
/// CRC), `.text` and static RAM within budget, instructions per actor step and per inference
/// within budget.
pub fn check(
    image: &Path,
    flight_image: &Path,
    signed_flight_image: Option<&Path>,
    scenario: &Path,
    package: &Path,
    budgets_path: &Path,
    timeout_s: u64,
) -> anyhow::Result<TargetReport> {
    let budgets: Budgets = serde_json::from_slice(
        &std::fs::read(budgets_path)
            .with_context(|| format!("reading {}", budgets_path.display()))?,
    )
    .with_context(|| format!("parsing {}", budgets_path.display()))?;
    let elf = std::fs::read(image).with_context(|| format!("reading {}", image.display()))?;
    let sections = section_sizes(&elf)?;
    let flight_elf = std::fs::read(flight_image)
        .with_context(|| format!("reading {}", flight_image.display()))?;
    let flight_sections = section_sizes(&flight_elf)?;
    let signed_flight_sections = signed_flight_image
        .map(|path| {
            let elf = std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
            section_sizes(&elf)
        })
        .transpose()?;
    let commands =
        std::fs::read(scenario.join("commands.bin")).context("reading scenario commands.bin")?;
    let host_crc32 = commands_crc32(&commands);
    let host_ticks = commands.len() / ckmfly_firmware::control::COMMAND_RECORD_LEN;
    let output = run_qemu(image, package, Duration::from_secs(timeout_s))?;
    let values = parse_values(&output);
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
    let text = flight_sections.get(".text").copied().unwrap_or(u64::MAX);
    if text > budgets.text_bytes_max {
        failures.push(format!(
            ".text {text} B > budget {} B",
            budgets.text_bytes_max
        ));
    }
    let ram = flight_sections.get(".data").copied().unwrap_or(0)
        + flight_sections.get(".bss").copied().unwrap_or(0);
    if ram > budgets.static_ram_bytes_max {
        failures.push(format!(
            "static RAM {ram} B > budget {} B",
            budgets.static_ram_bytes_max
        ));
    }
    match get("actor_step_instr_max") {
        Some(n) if n <= budgets.actor_step_instructions_max => {}
        other => failures.push(format!(
            "actor step instructions {other:?} > budget {}",
            budgets.actor_step_instructions_max
        )),
    }
    match get("inference_instr") {
        Some(n) if n <= budgets.inference_instructions_max => {}
        other => failures.push(format!(
            "inference instructions {other:?} > budget {}",
            budgets.inference_instructions_max
        )),
    }
    match get("stack_high_water_bytes") {
        Some(n) if n <= budgets.stack_bytes_max => {}
        other => failures.push(format!(
            "stack high-water mark {other:?} B > budget {} B",
            budgets.stack_bytes_max
        )),
    }
    if let Some(sections) = &signed_flight_sections {
        let text = sections.get(".text").copied().unwrap_or(u64::MAX);
        if text > budgets.signed_text_bytes_max {
            failures.push(format!(
                "release image .text {text} B > budget {} B",
                budgets.signed_text_bytes_max
            ));
        }
    }
    // A release replay image checks the flashed package's signature first and reports its cost.
    if values.get("signed").map(String::as_str) == Some("1") {
        match get("verify_instr") {
            Some(n) if n <= budgets.verify_instructions_max => {}
            other => failures.push(format!(
                "signature check instructions {other:?} > budget {}",
                budgets.verify_instructions_max
            )),
        }
        match get("verify_stack_bytes") {
            Some(n) if n <= budgets.verify_stack_bytes_max => {}
            other => failures.push(format!(
                "signature check stack {other:?} B > budget {} B",
                budgets.verify_stack_bytes_max
            )),
        }
    }
    Ok(TargetReport {
        sections,
        flight_sections,
        signed_flight_sections,
        values,
        host_crc32,
        budgets,
        failures,
    })
}
