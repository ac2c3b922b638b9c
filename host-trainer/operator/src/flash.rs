//! Flash targets: where a package slot may go on the flight controllers ckmfly exports for.
//!
//! A slot must start on a sector boundary (flash erases whole sectors; a slot sharing a sector
//! with the image would erase code), lie after the flight image's reserved sectors and fit,
//! trailer included, before the end of flash. Sector maps are the reference manuals' (RM0090
//! for STM32F405/F427, RM0433 for STM32H743); the QEMU board's layout is `target-m4/memory.x`.

use serde::{Deserialize, Serialize};

/// A flight controller's flash, as far as the package slot is concerned.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum FlashTarget {
    /// STM32F405 (Pixhawk-class FMUv2, 1 MiB): 4 × 16 KiB, 64 KiB, 7 × 128 KiB sectors; the
    /// image keeps the first 128 KiB.
    #[default]
    Stm32f405,
    /// STM32F427 (FMUv3, 2 MiB in two banks of the F405's layout); the image keeps 128 KiB.
    Stm32f427,
    /// STM32H743 (FMUv6, 2 MiB): 16 × 128 KiB sectors; the image keeps the first sector.
    Stm32h743,
    /// QEMU's mps2-an386 as the CI image links it: the package region is 0x0030_0000..+1 MiB.
    Mps2An386,
}

/// Why a slot does not fit the target.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlotError {
    /// The slot does not start in the target's flash.
    OutsideFlash {
        /// First byte of flash.
        flash_start: u32,
        /// One past the last byte of flash.
        flash_end: u64,
    },
    /// The slot starts inside the sectors the flight image occupies.
    OverlapsImage {
        /// First address after the image's sectors.
        image_end: u32,
    },
    /// The slot does not start on a sector boundary.
    Misaligned {
        /// The sector boundaries on either side.
        previous: u32,
        /// The next boundary.
        next: u64,
    },
    /// The package runs past the end of flash.
    DoesNotFit {
        /// One past the package's last byte.
        end: u64,
        /// One past the last byte of flash.
        flash_end: u64,
    },
}

impl std::fmt::Display for SlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            SlotError::OutsideFlash {
                flash_start,
                flash_end,
            } => write!(
                f,
                "the slot is outside flash ({flash_start:#010x}..{flash_end:#010x})"
            ),
            SlotError::OverlapsImage { image_end } => write!(
                f,
                "the slot overlaps the flight image's sectors (they end at {image_end:#010x})"
            ),
            SlotError::Misaligned { previous, next } => write!(
                f,
                "the slot does not start on a sector boundary (nearest: {previous:#010x} or \
                 {next:#010x})"
            ),
            SlotError::DoesNotFit { end, flash_end } => write!(
                f,
                "the package runs past the end of flash ({end:#010x} > {flash_end:#010x})"
            ),
        }
    }
}

impl std::error::Error for SlotError {}

const KIB: u32 = 1024;
const F4_BANK: [(u32, u32); 3] = [(4, 16 * KIB), (1, 64 * KIB), (7, 128 * KIB)];

impl FlashTarget {
    /// First byte of flash.
    pub fn flash_start(self) -> u32 {
        match self {
            FlashTarget::Mps2An386 => 0,
            _ => 0x0800_0000,
        }
    }

    /// Sector sizes in address order (bytes).
    fn sectors(self) -> Vec<u32> {
        let expand = |layout: &[(u32, u32)]| -> Vec<u32> {
            layout
                .iter()
                .flat_map(|&(count, size)| std::iter::repeat_n(size, count as usize))
                .collect()
        };
        match self {
            FlashTarget::Stm32f405 => expand(&F4_BANK),
            FlashTarget::Stm32f427 => [expand(&F4_BANK), expand(&F4_BANK)].concat(),
            FlashTarget::Stm32h743 => expand(&[(16, 128 * KIB)]),
            // Code memory (no erase sectors): 3 MiB of image, then the 1 MiB package region.
            FlashTarget::Mps2An386 => vec![3 * 1024 * KIB, 1024 * KIB],
        }
    }

    /// Bytes at the start of flash the flight image keeps.
    fn image_bytes(self) -> u32 {
        match self {
            FlashTarget::Mps2An386 => 3 * 1024 * KIB,
            // The F4s' first five sectors (4 × 16 + 64 KiB); the H743's first sector.
            FlashTarget::Stm32f405 | FlashTarget::Stm32f427 | FlashTarget::Stm32h743 => 128 * KIB,
        }
    }

    /// Checks a slot of `len` bytes at `address`.
    pub fn check_slot(self, address: u32, len: usize) -> Result<(), SlotError> {
        let start = self.flash_start();
        let sectors = self.sectors();
        let flash_end = start as u64 + sectors.iter().map(|&s| s as u64).sum::<u64>();
        if address < start || address as u64 >= flash_end {
            return Err(SlotError::OutsideFlash {
                flash_start: start,
                flash_end,
            });
        }
        let image_end = start + self.image_bytes();
        if address < image_end {
            return Err(SlotError::OverlapsImage { image_end });
        }
        let mut boundary = start as u64;
        for size in sectors {
            let next = boundary + size as u64;
            if (address as u64) < next {
                if address as u64 != boundary {
                    return Err(SlotError::Misaligned {
                        previous: boundary as u32,
                        next,
                    });
                }
                break;
            }
            boundary = next;
        }
        let end = address as u64 + len as u64;
        if end > flash_end {
            return Err(SlotError::DoesNotFit { end, flash_end });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_are_checked_against_the_reference_manuals_layouts() {
        let f405 = FlashTarget::Stm32f405;
        // The default slot (sector 8) and the last sector take a 16 KB package.
        assert_eq!(f405.check_slot(0x0808_0000, 16_493), Ok(()));
        assert_eq!(f405.check_slot(0x080E_0000, 16_493), Ok(()));
        assert!(matches!(
            f405.check_slot(0, 10),
            Err(SlotError::OutsideFlash { .. })
        ));
        assert!(matches!(
            f405.check_slot(0x2000_0000, 10),
            Err(SlotError::OutsideFlash { .. })
        ));
        assert_eq!(
            f405.check_slot(0x0808_0001, 10),
            Err(SlotError::Misaligned {
                previous: 0x0808_0000,
                next: 0x080A_0000
            })
        );
        assert_eq!(
            f405.check_slot(0x0800_4000, 10),
            Err(SlotError::OverlapsImage {
                image_end: 0x0802_0000
            })
        );
        assert_eq!(
            f405.check_slot(0x080E_0000, 200_000),
            Err(SlotError::DoesNotFit {
                end: 0x080E_0000 + 200_000,
                flash_end: 0x0810_0000
            })
        );
        // The F427's second bank starts over with 16 KiB sectors at 1 MiB.
        let f427 = FlashTarget::Stm32f427;
        assert_eq!(f427.check_slot(0x0810_4000, 100), Ok(()));
        assert!(f405.check_slot(0x0810_4000, 100).is_err());
        assert!(matches!(
            FlashTarget::Stm32h743.check_slot(0x0803_0000, 100),
            Err(SlotError::Misaligned { .. })
        ));
        assert_eq!(FlashTarget::Stm32h743.check_slot(0x0802_0000, 100), Ok(()));
        // What CI flashes.
        assert_eq!(
            FlashTarget::Mps2An386.check_slot(0x0030_0000, 16_493),
            Ok(())
        );
        assert!(FlashTarget::Mps2An386.check_slot(0x0020_0000, 100).is_err());
    }
}
