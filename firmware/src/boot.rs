//! What the boot stage decides before a flight image starts: which operator keys it trusts,
//! the highest mission number it has accepted, and whether the flashed package may fly now.
//!
//! The state lives in a **security record** kept in two flash slots ([`RECORD_LEN`] bytes each,
//! little endian, CRC-32 as the package header's):
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 4 | magic `b"CKNV"` |
//! | 4 | 2 | record length (288) |
//! | 6 | 2 | record version (1) |
//! | 8 | 8 | generation: one more at every write |
//! | 16 | 8 | highest sequence number accepted (packages and key updates) |
//! | 24 | 1 | trusted keys (1..=4) |
//! | 25 | 1 | retired keys (0..=4) |
//! | 26 | 2 | reserved (0) |
//! | 28 | 128 | trusted keys, 4 × 32 bytes (unused: zero) |
//! | 156 | 128 | retired keys, 4 × 32 bytes, oldest first (unused: zero) |
//! | 284 | 4 | CRC-32 of bytes 0..284 |
//!
//! The valid record with the highest generation is the state; with none valid, the keys the
//! boot stage was built with and sequence 0. A write goes to the *other* slot (erase, then
//! program), so a power cut at any point leaves the state before or after it, never neither:
//! a torn slot fails its CRC and the untouched one still holds. [`commit`] is only called
//! once a package or key update has fully verified.

use ckmfly_shared::header::CRC32;
use ckmfly_shared::keyupdate::{KEY_UPDATE_SIGNED_LEN, KeyAction, KeyUpdate, KeyUpdateFormatError};
use ckmfly_shared::le;
use ckmfly_shared::signature::WindowCheck;

use crate::error::PackageError;
use crate::signature::{PublicKey, Trust, Verified, verify_ed25519, verify_slot};

/// Record magic.
pub const RECORD_MAGIC: [u8; 4] = *b"CKNV";
/// Record length in bytes.
pub const RECORD_LEN: usize = 288;
/// Record layout version.
pub const RECORD_VERSION: u16 = 1;
/// Most operator keys trusted at once.
pub const MAX_TRUSTED_KEYS: usize = 4;
/// Most retired keys remembered (older ones are forgotten and refused as unknown signers).
pub const MAX_RETIRED_KEYS: usize = 4;

const TRUSTED_AT: usize = 28;
const RETIRED_AT: usize = TRUSTED_AT + 32 * MAX_TRUSTED_KEYS;
const CRC_AT: usize = RETIRED_AT + 32 * MAX_RETIRED_KEYS;

/// A fixed-capacity list of keys.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Keys<const N: usize> {
    keys: [PublicKey; N],
    len: usize,
}

impl<const N: usize> Keys<N> {
    const fn empty() -> Self {
        Keys {
            keys: [[0; 32]; N],
            len: 0,
        }
    }

    fn as_slice(&self) -> &[PublicKey] {
        self.keys.get(..self.len).unwrap_or(&[])
    }

    fn contains(&self, key: &PublicKey) -> bool {
        self.as_slice().contains(key)
    }

    /// Appends; `false` when full.
    fn push(&mut self, key: PublicKey) -> bool {
        match self.keys.get_mut(self.len) {
            Some(slot) => {
                *slot = key;
                self.len += 1;
                true
            }
            None => false,
        }
    }

    /// Appends, dropping the oldest when full.
    fn push_dropping_oldest(&mut self, key: PublicKey) {
        if !self.push(key) {
            self.keys.rotate_left(1);
            if let Some(last) = self.keys.last_mut() {
                *last = key;
            }
        }
    }

    /// Removes `key`, keeping the order of the rest (element by element: `rotate_left` would
    /// leave a length check the boot stage's panic-site proof cannot admit).
    fn remove(&mut self, key: &PublicKey) {
        let Some(at) = self.as_slice().iter().position(|k| k == key) else {
            return;
        };
        for k in at..self.len.saturating_sub(1) {
            if let Some(next) = self.keys.get(k + 1).copied()
                && let Some(slot) = self.keys.get_mut(k)
            {
                *slot = next;
            }
        }
        self.len -= 1;
        if let Some(freed) = self.keys.get_mut(self.len) {
            *freed = [0; 32];
        }
    }
}

/// The boot stage's trust and anti-rollback state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SecurityState {
    generation: u64,
    highest_sequence: u64,
    trusted: Keys<MAX_TRUSTED_KEYS>,
    retired: Keys<MAX_RETIRED_KEYS>,
}

impl SecurityState {
    /// The state of an aircraft whose record slots are blank: `built_in` trusted (at most the
    /// first [`MAX_TRUSTED_KEYS`]), nothing accepted yet.
    pub fn factory(built_in: &[PublicKey]) -> SecurityState {
        let mut trusted = Keys::empty();
        for key in built_in {
            if !trusted.contains(key) {
                trusted.push(*key);
            }
        }
        SecurityState {
            generation: 0,
            highest_sequence: 0,
            trusted,
            retired: Keys::empty(),
        }
    }

    /// A state with these keys and this highest number (a host tool asking what an aircraft in
    /// that state would say); `None` with no trusted key or more than either list holds.
    pub fn with_keys(
        trusted: &[PublicKey],
        retired: &[PublicKey],
        highest_sequence: u64,
    ) -> Option<SecurityState> {
        let mut state = SecurityState::factory(&[]).accepting(highest_sequence);
        for key in trusted {
            if !state.trusted.contains(key) && !state.trusted.push(*key) {
                return None;
            }
        }
        for key in retired {
            if !state.retired.contains(key) && !state.retired.push(*key) {
                return None;
            }
        }
        (state.trusted.len > 0).then_some(state)
    }

    /// Writes so far (0: the factory state, never written).
    pub fn generation(&self) -> u64 {
        self.generation
    }

    /// The highest sequence number accepted.
    pub fn highest_sequence(&self) -> u64 {
        self.highest_sequence
    }

    /// Keys whose packages fly.
    pub fn trusted(&self) -> &[PublicKey] {
        self.trusted.as_slice()
    }

    /// Retired keys still remembered.
    pub fn retired(&self) -> &[PublicKey] {
        self.retired.as_slice()
    }

    /// What the signature check trusts in this state.
    pub fn trust(&self, accept_unsigned: bool) -> Trust<'_> {
        Trust {
            keys: self.trusted(),
            retired: self.retired(),
            accept_unsigned,
        }
    }

    /// The record's bytes.
    pub fn encode(&self) -> [u8; RECORD_LEN] {
        let mut out = [0u8; RECORD_LEN];
        let head: [&[u8]; 8] = [
            &RECORD_MAGIC,
            &(RECORD_LEN as u16).to_le_bytes(),
            &RECORD_VERSION.to_le_bytes(),
            &self.generation.to_le_bytes(),
            &self.highest_sequence.to_le_bytes(),
            &[self.trusted.len as u8],
            &[self.retired.len as u8],
            &[0, 0],
        ];
        let mut at = 0;
        for field in head {
            put(&mut out, at, field);
            at += field.len();
        }
        for (k, key) in self.trusted.keys.iter().enumerate() {
            put(&mut out, TRUSTED_AT + 32 * k, key);
        }
        for (k, key) in self.retired.keys.iter().enumerate() {
            put(&mut out, RETIRED_AT + 32 * k, key);
        }
        let crc = CRC32.checksum(out.get(..CRC_AT).unwrap_or(&[]));
        put(&mut out, CRC_AT, &crc.to_le_bytes());
        out
    }

    /// A record's state, or `None` when the bytes are not a whole, intact record (blank,
    /// torn, or another layout).
    pub fn decode(bytes: &[u8]) -> Option<SecurityState> {
        let bytes = bytes.get(..RECORD_LEN)?;
        if bytes.get(..4)? != RECORD_MAGIC
            || le::u16_at(bytes, 4)? != RECORD_LEN as u16
            || le::u16_at(bytes, 6)? != RECORD_VERSION
            || le::u32_at(bytes, CRC_AT)? != CRC32.checksum(bytes.get(..CRC_AT)?)
        {
            return None;
        }
        let (trusted_len, retired_len) = (*bytes.get(24)? as usize, *bytes.get(25)? as usize);
        if trusted_len == 0 || trusted_len > MAX_TRUSTED_KEYS || retired_len > MAX_RETIRED_KEYS {
            return None;
        }
        let mut state = SecurityState {
            generation: le::u64_at(bytes, 8)?,
            highest_sequence: le::u64_at(bytes, 16)?,
            trusted: Keys::empty(),
            retired: Keys::empty(),
        };
        for k in 0..trusted_len {
            state
                .trusted
                .push(le::array_at(bytes, TRUSTED_AT + 32 * k)?);
        }
        for k in 0..retired_len {
            state
                .retired
                .push(le::array_at(bytes, RETIRED_AT + 32 * k)?);
        }
        Some(state)
    }

    /// This state with `sequence` accepted (the highest never goes down).
    pub fn accepting(&self, sequence: u64) -> SecurityState {
        SecurityState {
            highest_sequence: self.highest_sequence.max(sequence),
            ..*self
        }
    }
}

fn put(out: &mut [u8], at: usize, bytes: &[u8]) {
    if let Some(dst) = out.get_mut(at..at + bytes.len()) {
        dst.copy_from_slice(bytes);
    }
}

/// One of the record's two flash slots.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Slot {
    /// The first slot (written first on a blank aircraft).
    A,
    /// The second slot.
    B,
}

impl Slot {
    /// The other slot.
    pub const fn other(self) -> Slot {
        match self {
            Slot::A => Slot::B,
            Slot::B => Slot::A,
        }
    }
}

/// The two sectors that hold the record: erase sets every byte to `0xFF`, program writes bytes
/// in order (a power cut may stop either part way).
pub trait RecordFlash {
    /// The first [`RECORD_LEN`] bytes of `slot`.
    fn read(&self, slot: Slot) -> [u8; RECORD_LEN];
    /// Erases `slot`.
    fn erase(&mut self, slot: Slot);
    /// Programs `bytes` at the start of an erased `slot`.
    fn program(&mut self, slot: Slot, bytes: &[u8; RECORD_LEN]);
}

/// The state read from flash and where it came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stored {
    /// The state.
    pub state: SecurityState,
    /// The slot that holds it; `None` for the factory state.
    pub slot: Option<Slot>,
}

/// Reads the state: the intact record with the highest generation, else the factory state.
pub fn load(flash: &impl RecordFlash, built_in: &[PublicKey]) -> Stored {
    let a = SecurityState::decode(&flash.read(Slot::A));
    let b = SecurityState::decode(&flash.read(Slot::B));
    match (a, b) {
        (Some(a), Some(b)) if b.generation > a.generation => Stored {
            state: b,
            slot: Some(Slot::B),
        },
        (Some(a), _) => Stored {
            state: a,
            slot: Some(Slot::A),
        },
        (None, Some(b)) => Stored {
            state: b,
            slot: Some(Slot::B),
        },
        (None, None) => Stored {
            state: SecurityState::factory(built_in),
            slot: None,
        },
    }
}

/// Writes `next` as the new state into the slot `current` does not hold, one generation on.
/// A no-op when nothing changed (flash wears; a blank aircraft stays blank until it accepts
/// something). Returns what is stored afterwards.
pub fn commit(flash: &mut impl RecordFlash, current: &Stored, next: &SecurityState) -> Stored {
    let unchanged = SecurityState {
        generation: current.state.generation,
        ..*next
    } == current.state;
    if unchanged {
        return *current;
    }
    let state = SecurityState {
        generation: current.state.generation.saturating_add(1),
        ..*next
    };
    let slot = current.slot.map_or(Slot::A, Slot::other);
    flash.erase(slot);
    flash.program(slot, &state.encode());
    Stored {
        state,
        slot: Some(slot),
    }
}

/// A package the boot stage lets through, before its window is checked.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Admitted {
    /// What the signature check found.
    pub verified: Verified,
}

impl Admitted {
    /// The state to store once this package flies (its number accepted).
    pub fn state_after(&self, state: &SecurityState) -> SecurityState {
        match self.verified.stamp {
            Some(stamp) => state.accepting(stamp.sequence),
            None => *state,
        }
    }

    /// Refuses the package if `now_s` (Unix seconds, from GNSS) is outside its window. An
    /// unsigned package (development boot stage only) has none.
    pub fn check_time(&self, now_s: u64) -> Result<(), PackageError> {
        match self.verified.stamp.map(|s| s.validity.check(now_s)) {
            None | Some(WindowCheck::Valid) => Ok(()),
            Some(WindowCheck::Expired) => Err(PackageError::Expired),
            Some(WindowCheck::NotYetValid) => Err(PackageError::NotYetValid),
        }
    }
}

/// The signature (by a key `state` trusts, not one it retired) and the sequence number (not
/// below the highest accepted; the same number again is the same mission booted again).
pub fn admit(
    slot: &[u8],
    state: &SecurityState,
    accept_unsigned: bool,
) -> Result<Admitted, PackageError> {
    let verified = verify_slot(slot, state.trust(accept_unsigned))?;
    if let Some(stamp) = verified.stamp
        && stamp.sequence < state.highest_sequence
    {
        return Err(PackageError::RolledBack {
            sequence: stamp.sequence,
            highest: state.highest_sequence,
        });
    }
    Ok(Admitted { verified })
}

/// Why a key update was not applied.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyUpdateError {
    /// The bytes are not a key-update record.
    Format(KeyUpdateFormatError),
    /// Signed by a key this aircraft does not trust.
    UnknownSigner,
    /// Signed by a retired key.
    RetiredSigner,
    /// The signature does not verify.
    BadSignature,
    /// Its sequence number is not above the highest accepted: already applied, or a replay.
    Stale,
    /// Trusting a fifth key.
    KeySetFull,
    /// Retiring the last trusted key (nothing could be signed for this aircraft again).
    LastKey,
    /// Trusting a key that is already trusted, or one retired before (retired keys stay
    /// retired).
    AlreadyKnown,
    /// Retiring a key that is not trusted.
    NotTrusted,
}

impl KeyUpdateError {
    /// The short name the boot stage reports (`error=key-update-…`).
    pub fn code(&self) -> &'static str {
        match self {
            KeyUpdateError::Format(_) => "key-update-format",
            KeyUpdateError::UnknownSigner => "key-update-unknown-signer",
            KeyUpdateError::RetiredSigner => "key-update-retired-signer",
            KeyUpdateError::BadSignature => "key-update-bad-signature",
            KeyUpdateError::Stale => "key-update-stale",
            KeyUpdateError::KeySetFull => "key-update-key-set-full",
            KeyUpdateError::LastKey => "key-update-last-key",
            KeyUpdateError::AlreadyKnown => "key-update-already-known",
            KeyUpdateError::NotTrusted => "key-update-not-trusted",
        }
    }
}

impl core::fmt::Display for KeyUpdateError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            KeyUpdateError::Format(e) => write!(f, "{e}"),
            KeyUpdateError::UnknownSigner => {
                f.write_str("the key update is signed by a key this aircraft does not trust")
            }
            KeyUpdateError::RetiredSigner => {
                f.write_str("the key update is signed by a retired key")
            }
            KeyUpdateError::BadSignature => {
                f.write_str("the key update's signature does not verify")
            }
            KeyUpdateError::Stale => f.write_str(
                "the key update's sequence number is not above the highest accepted \
                 (already applied, or replayed)",
            ),
            KeyUpdateError::KeySetFull => write!(
                f,
                "the aircraft already trusts {MAX_TRUSTED_KEYS} keys; retire one first"
            ),
            KeyUpdateError::LastKey => f.write_str(
                "retiring the last trusted key would leave nothing that can sign for this aircraft",
            ),
            KeyUpdateError::AlreadyKnown => f.write_str(
                "the key is already trusted, or was retired (retired keys stay retired)",
            ),
            KeyUpdateError::NotTrusted => f.write_str("the key to retire is not trusted"),
        }
    }
}

impl core::error::Error for KeyUpdateError {}

/// The state after the key update in `bytes` (numbered above every sequence number accepted
/// so far, signed by a key `state` trusts), whose number becomes the highest accepted.
pub fn apply_key_update(
    state: &SecurityState,
    bytes: &[u8],
) -> Result<SecurityState, KeyUpdateError> {
    let update = KeyUpdate::decode(bytes).map_err(KeyUpdateError::Format)?;
    // An update numbered at or below the highest accepted changes nothing whoever signed it
    // (one left in its slot after it was applied, or a replay): ignored before any crypto.
    if update.sequence <= state.highest_sequence {
        return Err(KeyUpdateError::Stale);
    }
    if state.retired.contains(&update.signer) {
        return Err(KeyUpdateError::RetiredSigner);
    }
    if !state.trusted.contains(&update.signer) {
        return Err(KeyUpdateError::UnknownSigner);
    }
    let signed = KeyUpdate::signed_part(
        update.action,
        update.sequence,
        &update.subject,
        &update.signer,
    );
    debug_assert_eq!(signed.len(), KEY_UPDATE_SIGNED_LEN);
    if !verify_ed25519(&signed, &update.signer, &update.signature) {
        return Err(KeyUpdateError::BadSignature);
    }
    let mut next = state.accepting(update.sequence);
    match update.action {
        KeyAction::Trust => {
            if next.trusted.contains(&update.subject) || next.retired.contains(&update.subject) {
                return Err(KeyUpdateError::AlreadyKnown);
            }
            if !next.trusted.push(update.subject) {
                return Err(KeyUpdateError::KeySetFull);
            }
        }
        KeyAction::Retire => {
            if !next.trusted.contains(&update.subject) {
                return Err(KeyUpdateError::NotTrusted);
            }
            if next.trusted.len == 1 {
                return Err(KeyUpdateError::LastKey);
            }
            next.trusted.remove(&update.subject);
            next.retired.push_dropping_oldest(update.subject);
        }
    }
    Ok(next)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Flash that loses power after `budget` byte operations (erasing or programming one byte
    /// each), as a torn write leaves it.
    struct TornFlash {
        slots: [[u8; RECORD_LEN]; 2],
        budget: usize,
    }

    impl TornFlash {
        fn slot(&mut self, slot: Slot) -> &mut [u8; RECORD_LEN] {
            &mut self.slots[slot as usize]
        }
    }

    impl RecordFlash for TornFlash {
        fn read(&self, slot: Slot) -> [u8; RECORD_LEN] {
            self.slots[slot as usize]
        }
        fn erase(&mut self, slot: Slot) {
            for at in 0..RECORD_LEN {
                if self.budget == 0 {
                    return;
                }
                self.budget -= 1;
                self.slot(slot)[at] = 0xFF;
            }
        }
        fn program(&mut self, slot: Slot, bytes: &[u8; RECORD_LEN]) {
            for (at, byte) in bytes.iter().enumerate() {
                if self.budget == 0 {
                    return;
                }
                self.budget -= 1;
                // NOR flash programs by clearing bits.
                self.slot(slot)[at] &= byte;
            }
        }
    }

    fn key(n: u8) -> PublicKey {
        [n; 32]
    }

    #[test]
    fn records_round_trip_and_any_damage_reads_as_no_record() {
        let mut state = SecurityState::factory(&[key(1), key(2)]).accepting(77);
        state.retired.push(key(9));
        state.generation = 5;
        let bytes = state.encode();
        assert_eq!(SecurityState::decode(&bytes), Some(state));
        assert_eq!(SecurityState::decode(&[0xFF; RECORD_LEN]), None);
        assert_eq!(SecurityState::decode(&bytes[..RECORD_LEN - 1]), None);
        for at in 0..RECORD_LEN {
            let mut damaged = bytes;
            damaged[at] ^= 0x10;
            assert_eq!(SecurityState::decode(&damaged), None, "byte {at}");
        }
    }

    /// Every torn-write state of three commits in a row (a blank aircraft's first write into
    /// slot A, then B, then A again): after a power cut at any byte boundary of the erase or
    /// the program, the state read back is the one before the write or the one after it.
    #[test]
    fn a_power_cut_at_any_byte_of_either_slot_leaves_the_old_or_the_new_state() {
        let built_in = [key(1)];
        let steps = [
            SecurityState::factory(&built_in).accepting(3),
            SecurityState::factory(&built_in).accepting(4),
            SecurityState::factory(&[key(1), key(2)]).accepting(9),
        ];
        let mut flash = TornFlash {
            slots: [[0xFF; RECORD_LEN]; 2],
            budget: usize::MAX,
        };
        let mut trials = 0;
        for (k, next) in steps.iter().enumerate() {
            let before = load(&flash, &built_in);
            let mut cut_states = 0;
            for budget in 0..=2 * RECORD_LEN {
                let mut torn = TornFlash {
                    slots: flash.slots,
                    budget,
                };
                let _ = commit(&mut torn, &before, next);
                let after = load(&torn, &built_in);
                let old = after.state == before.state;
                let new = after.state.highest_sequence == next.highest_sequence
                    && after.state.trusted() == next.trusted()
                    && after.state.generation == before.state.generation + 1;
                assert!(old || new, "write {k}, cut after {budget} bytes: {after:?}");
                // Only the complete program yields the new state (the CRC is the last bytes).
                assert_eq!(new, budget == 2 * RECORD_LEN, "write {k}, cut {budget}");
                cut_states += 1;
                trials += 1;
            }
            assert_eq!(cut_states, 2 * RECORD_LEN + 1);
            let written = commit(&mut flash, &before, next);
            assert_eq!(written.slot, Some([Slot::A, Slot::B, Slot::A][k]));
            assert_eq!(load(&flash, &built_in), written);
        }
        assert_eq!(trials, 3 * (2 * RECORD_LEN + 1));
        // Nothing new: no write at all.
        let stored = load(&flash, &built_in);
        let mut untouched = TornFlash {
            slots: flash.slots,
            budget: 0,
        };
        assert_eq!(commit(&mut untouched, &stored, &stored.state), stored);
    }

    #[test]
    fn the_higher_generation_wins_and_a_blank_aircraft_trusts_its_built_in_keys() {
        let blank = TornFlash {
            slots: [[0xFF; RECORD_LEN]; 2],
            budget: 0,
        };
        let stored = load(&blank, &[key(1), key(1), key(2)]);
        assert_eq!(stored.slot, None);
        assert_eq!(stored.state.trusted(), &[key(1), key(2)]);
        assert_eq!(stored.state.highest_sequence(), 0);
        let mut older = SecurityState::factory(&[key(1)]).accepting(10);
        older.generation = 7;
        let mut newer = older.accepting(12);
        newer.generation = 8;
        let flash = TornFlash {
            slots: [newer.encode(), older.encode()],
            budget: 0,
        };
        assert_eq!(load(&flash, &[]).slot, Some(Slot::A));
        let flash = TornFlash {
            slots: [older.encode(), newer.encode()],
            budget: 0,
        };
        assert_eq!(load(&flash, &[]).state, newer);
    }
}
