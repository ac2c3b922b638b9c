//! Recorded trace of a run: what the controller saw and commanded, tick by tick, in the
//! firmware's fixed record layouts (`ckmfly_firmware::control::record`), so the Cortex-M4
//! image replays the inputs and compares its outputs byte for byte.

use ckmfly_firmware::{Command, Sensors};

/// One tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TraceTick {
    /// Input.
    pub sensors: Sensors,
    /// Output.
    pub command: Command,
}

/// Concatenated sensor records.
pub fn inputs_bytes(trace: &[TraceTick]) -> Vec<u8> {
    trace.iter().flat_map(|t| t.sensors.to_record()).collect()
}

/// Concatenated command records.
pub fn commands_bytes(trace: &[TraceTick]) -> Vec<u8> {
    trace.iter().flat_map(|t| t.command.to_record()).collect()
}

/// CRC-32/ISO-HDLC of a command stream (what the image reports).
pub fn commands_crc32(commands: &[u8]) -> u32 {
    ckmfly_shared::header::CRC32.checksum(commands)
}
