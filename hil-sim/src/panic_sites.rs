//! Where a Cortex-M image can reach the panic machinery, read from its machine code.
//!
//! The development flight image proves "no panic path" at link time (its panic handler names an
//! undefined symbol). The release image links the Ed25519 verifier, whose library keeps one
//! bounds check the compiler cannot remove, so its panic handler must exist; this check proves
//! the next best thing: on the direct-call graph of the image (Thumb-2 `BL`, `B`, `B<c>`,
//! `CBZ`/`CBNZ`), every path from the entry point to a `core::panicking` function passes
//! through one allowed function (the signature check, which returns before a controller
//! exists). Indirect calls (`BLX Rm`, `BX Rm` other than `BX LR`) reachable from the entry
//! are reported, since the graph cannot follow them; the check fails on any but those in the
//! named hand-off functions (the boot stage's jump into the flight image, which is another
//! image, checked on its own).

use crate::error::HilError;

use std::collections::{BTreeMap, BTreeSet};

use object::{Object, ObjectSection, ObjectSymbol, SymbolKind};

/// What the check found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PanicReport {
    /// Functions in the image.
    pub functions: usize,
    /// Functions reachable from the entry point without passing through an allowed function.
    pub reachable: usize,
    /// `core::panicking` functions among them (must be none).
    pub panics_reachable: Vec<String>,
    /// Indirect branches in reachable functions (must be none).
    pub indirect_in: Vec<String>,
    /// Allowed functions from which a panic function is reachable (the confined paths).
    pub confined_in: Vec<String>,
    /// Hand-off functions reached that hold an indirect branch (the allowed ones).
    pub hand_offs: Vec<String>,
}

impl PanicReport {
    /// No panic path outside the allowed functions, and nothing the graph cannot follow.
    pub fn passed(&self) -> bool {
        self.panics_reachable.is_empty() && self.indirect_in.is_empty()
    }
}

struct Function {
    name: String,
    start: u64,
    end: u64,
}

fn is_panic(name: &str) -> bool {
    name.starts_with("core::panicking::")
        || name.starts_with("core::slice::index::slice_")
        || name.starts_with("core::result::unwrap_failed")
        || name.starts_with("core::option::unwrap_failed")
        || name.starts_with("core::option::expect_failed")
        || name.contains("rust_begin_unwind")
}

/// Branch targets and indirect branches of the Thumb-2 code in `code` at `address`.
fn branches(code: &[u8], address: u64, data: &[(u64, u64)]) -> (Vec<u64>, bool) {
    let half = |at: usize| {
        code.get(at..at + 2)
            .map(|b| u16::from_le_bytes([b[0], b[1]]) as u32)
    };
    let in_data = |pc: u64| data.iter().any(|&(s, e)| pc >= s && pc < e);
    let sign = |value: u32, bits: u32| ((value << (32 - bits)) as i32 >> (32 - bits)) as i64;
    let (mut targets, mut indirect) = (Vec::new(), false);
    let mut at = 0usize;
    while let Some(hw1) = half(at) {
        let pc = address + at as u64;
        if in_data(pc) {
            at += 2;
            continue;
        }
        let wide = matches!(hw1 >> 11, 0b11101..=0b11111);
        if wide {
            let Some(hw2) = half(at + 2) else { break };
            if hw1 >> 11 == 0b11110 && hw2 & 0x8000 != 0 {
                let s = (hw1 >> 10) & 1;
                let (j1, j2) = ((hw2 >> 13) & 1, (hw2 >> 11) & 1);
                match hw2 & 0xD000 {
                    // BL and B.W (T4): S:I1:I2:imm10:imm11:0, I = NOT(J XOR S).
                    0xD000 | 0x9000 => {
                        let (i1, i2) = (!(j1 ^ s) & 1, !(j2 ^ s) & 1);
                        let imm = (s << 24)
                            | (i1 << 23)
                            | (i2 << 22)
                            | ((hw1 & 0x3FF) << 12)
                            | ((hw2 & 0x7FF) << 1);
                        targets.push((pc as i64 + 4 + sign(imm, 25)) as u64);
                    }
                    // B<c>.W (T3): S:J2:J1:imm6:imm11:0 (cond 111x is not a branch).
                    0x8000 if (hw1 >> 6) & 0xE != 0xE => {
                        let imm = (s << 20)
                            | (j2 << 19)
                            | (j1 << 18)
                            | ((hw1 & 0x3F) << 12)
                            | ((hw2 & 0x7FF) << 1);
                        targets.push((pc as i64 + 4 + sign(imm, 21)) as u64);
                    }
                    _ => {}
                }
            }
            at += 4;
            continue;
        }
        if hw1 >> 12 == 0b1101 && (hw1 >> 8) & 0xE != 0xE {
            targets.push((pc as i64 + 4 + sign((hw1 & 0xFF) << 1, 9)) as u64);
        } else if hw1 >> 11 == 0b11100 {
            targets.push((pc as i64 + 4 + sign((hw1 & 0x7FF) << 1, 12)) as u64);
        } else if hw1 & 0xF500 == 0xB100 {
            // CBZ / CBNZ: forward, i:imm5:0.
            let offset = (((hw1 >> 9) & 1) << 6) | (((hw1 >> 3) & 0x1F) << 1);
            targets.push(pc + 4 + offset as u64);
        } else if hw1 & 0xFF00 == 0x4700 && (hw1 >> 3) & 0xF != 14 {
            // BX Rm / BLX Rm with Rm ≠ LR: a call or jump the graph cannot follow.
            indirect = true;
        }
        at += 2;
    }
    (targets, indirect)
}

/// Callees by caller, as indices into the function list.
type Calls = BTreeMap<usize, BTreeSet<usize>>;

/// Address ranges (start, end) of data inside code sections.
type DataRanges = Vec<(u64, u64)>;

/// The image's functions (demangled, sorted by address, one per start) and its data ranges
/// (literal pools and jump tables, from the ARM mapping symbols).
fn symbols(file: &object::File<'_>) -> Result<(Vec<Function>, DataRanges), HilError> {
    let mut functions: Vec<Function> = Vec::new();
    let mut data_ranges = Vec::new();
    let mut mapping: Vec<(u64, bool)> = Vec::new();
    for symbol in file.symbols() {
        let name = symbol.name().unwrap_or("");
        // ARM mapping symbols: `$t` code, `$d` data (literal pools, jump tables).
        if name == "$d" || name.starts_with("$d.") {
            mapping.push((symbol.address() & !1, true));
        } else if name == "$t" || name.starts_with("$t.") {
            mapping.push((symbol.address() & !1, false));
        } else if symbol.kind() == SymbolKind::Text && symbol.size() > 0 {
            let start = symbol.address() & !1;
            functions.push(Function {
                // `{:#}`: without crate disambiguators and hashes.
                name: format!("{:#}", rustc_demangle::demangle(name)),
                start,
                end: start + symbol.size(),
            });
        }
    }
    mapping.sort();
    for (k, &(start, is_data)) in mapping.iter().enumerate() {
        if is_data {
            let end = mapping.get(k + 1).map_or(u64::MAX, |m| m.0);
            data_ranges.push((start, end));
        }
    }
    functions.sort_by_key(|f| f.start);
    functions.dedup_by_key(|f| f.start);
    if functions.is_empty() {
        let why = "no function symbols: build the image with its symbol table";
        return Err(elf_error(why));
    }
    Ok((functions, data_ranges))
}

/// Who calls whom (by index into `functions`) through direct branches, and which functions
/// hold an indirect branch.
fn call_graph(
    file: &object::File<'_>,
    functions: &[Function],
    data_ranges: &[(u64, u64)],
    function_at: impl Fn(u64) -> Option<usize>,
) -> Result<(Calls, BTreeSet<usize>), HilError> {
    let mut calls = Calls::new();
    let mut indirect = BTreeSet::new();
    for section in file.sections() {
        if section.kind() != object::SectionKind::Text {
            continue;
        }
        let code = section
            .data()
            .map_err(|e| elf_error(format!("reading a code section: {e}")))?;
        for (k, f) in functions.iter().enumerate() {
            let (Some(from), Some(to)) = (
                f.start.checked_sub(section.address()),
                f.end.checked_sub(section.address()),
            ) else {
                continue;
            };
            let Some(body) = code.get(from as usize..to as usize) else {
                continue;
            };
            let (targets, has_indirect) = branches(body, f.start, data_ranges);
            if has_indirect {
                indirect.insert(k);
            }
            let callees = calls.entry(k).or_default();
            callees.extend(
                targets
                    .into_iter()
                    .filter_map(&function_at)
                    .filter(|&callee| callee != k),
            );
        }
    }
    Ok((calls, indirect))
}

/// Checks `elf`: from `entry`, every path to the panic machinery passes through a function
/// whose name starts with one of `allowed`, and every indirect branch sits in a function whose
/// name starts with one of `hand_offs`.
pub fn check(
    elf: &[u8],
    entry: &str,
    allowed: &[&str],
    hand_offs: &[&str],
) -> Result<PanicReport, HilError> {
    let file = object::File::parse(elf).map_err(|e| elf_error(format!("not an ELF image: {e}")))?;
    let (functions, data_ranges) = symbols(&file)?;
    let function_at = |address: u64| {
        let k = functions.partition_point(|f| f.start <= address);
        k.checked_sub(1).filter(|&k| address < functions[k].end)
    };
    let (calls, indirect) = call_graph(&file, &functions, &data_ranges, function_at)?;
    let entry_index = functions
        .iter()
        .position(|f| f.name == entry)
        .ok_or_else(|| elf_error(format!("no function named {entry} in the image")))?;
    let is_allowed = |k: usize| allowed.iter().any(|a| functions[k].name.starts_with(a));
    let is_hand_off = |k: usize| hand_offs.iter().any(|a| functions[k].name.starts_with(a));
    let mut seen = BTreeSet::from([entry_index]);
    let mut stack = vec![entry_index];
    let mut confined = BTreeSet::new();
    while let Some(k) = stack.pop() {
        for &callee in calls.get(&k).into_iter().flatten() {
            if is_allowed(callee) {
                confined.insert(callee);
            } else if seen.insert(callee) {
                stack.push(callee);
            }
        }
    }
    // Which allowed functions actually reach a panic (so the check is seen to detect one).
    let reaches_panic = |start: usize| {
        let mut seen = BTreeSet::from([start]);
        let mut stack = vec![start];
        while let Some(k) = stack.pop() {
            if is_panic(&functions[k].name) {
                return true;
            }
            for &callee in calls.get(&k).into_iter().flatten() {
                if seen.insert(callee) {
                    stack.push(callee);
                }
            }
        }
        false
    };
    let names = |set: &mut dyn Iterator<Item = usize>| -> Vec<String> {
        set.map(|k| functions[k].name.clone()).collect()
    };
    Ok(PanicReport {
        functions: functions.len(),
        reachable: seen.len(),
        panics_reachable: names(
            &mut seen
                .iter()
                .copied()
                .filter(|&k| is_panic(&functions[k].name)),
        ),
        indirect_in: names(
            &mut seen
                .iter()
                .copied()
                .filter(|k| indirect.contains(k) && !is_hand_off(*k)),
        ),
        confined_in: names(&mut confined.iter().copied().filter(|&k| reaches_panic(k))),
        hand_offs: names(
            &mut seen
                .iter()
                .copied()
                .filter(|k| indirect.contains(k) && is_hand_off(*k)),
        ),
    })
}

/// [`HilError::Elf`] for an image given as bytes.
fn elf_error(why: impl Into<String>) -> HilError {
    HilError::Elf {
        path: "image".into(),
        why: why.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::branches;

    /// Encodings and targets as `llvm-objdump -d` prints them for the release flight image.
    #[test]
    fn thumb2_branches_decode_to_the_disassembler_targets() {
        let cases: [(u64, &[u8], u64); 7] = [
            (0x0400, &[0x07, 0xf0, 0xb6, 0xf8], 0x7570), // bl, forward
            (0x736e, &[0x00, 0xf0, 0xf8, 0xf8], 0x7562), // bl
            (0x0410, &[0xfb, 0xe7], 0x040a),             // b (T2), backward
            (0x04b4, &[0xf3, 0xd1], 0x049e),             // bne (T1)
            (0x160e, &[0xfe, 0xf7, 0x46, 0xbf], 0x049e), // b.w (T4), backward
            (0x2200, &[0x80, 0xf0, 0xb8, 0x80], 0x2374), // bhs.w (T3)
            (0x170e, &[0x48, 0xb3], 0x1764),             // cbz
        ];
        for (address, code, target) in cases {
            let (targets, indirect) = branches(code, address, &[]);
            assert_eq!(targets, vec![target], "at {address:#x}");
            assert!(!indirect);
        }
        // blx r3 is indirect; bx lr is a return.
        assert_eq!(branches(&[0x98, 0x47], 0, &[]), (vec![], true));
        assert_eq!(branches(&[0x70, 0x47], 0, &[]), (vec![], false));
        // Bytes in a data range ($d: literal pools) are not decoded.
        assert_eq!(
            branches(&[0x07, 0xf0, 0xb6, 0xf8], 0x400, &[(0x400, 0x404)]),
            (vec![], false)
        );
    }
}
