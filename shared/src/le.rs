//! Little-endian fields at byte offsets: the one reader the header, the flight RSS log, the
//! package's bulk arrays and the HIL record use. Every read is bounds-checked (the end offset
//! too, so no `at + N` can overflow) and returns `None` past the end; callers choose what a
//! short read means (an error, or zero where the format says so).

/// The `N` bytes at `at`, or `None` when they run past the end.
#[inline]
pub fn array_at<const N: usize>(bytes: &[u8], at: usize) -> Option<[u8; N]> {
    bytes.get(at..at.checked_add(N)?)?.try_into().ok()
}

/// `u16` at byte offset `at`.
#[inline]
pub fn u16_at(bytes: &[u8], at: usize) -> Option<u16> {
    array_at(bytes, at).map(u16::from_le_bytes)
}

/// `i16` at byte offset `at`.
#[inline]
pub fn i16_at(bytes: &[u8], at: usize) -> Option<i16> {
    array_at(bytes, at).map(i16::from_le_bytes)
}

/// `u32` at byte offset `at`.
#[inline]
pub fn u32_at(bytes: &[u8], at: usize) -> Option<u32> {
    array_at(bytes, at).map(u32::from_le_bytes)
}

/// `u64` at byte offset `at`.
#[inline]
pub fn u64_at(bytes: &[u8], at: usize) -> Option<u64> {
    array_at(bytes, at).map(u64::from_le_bytes)
}

/// `i32` at byte offset `at`.
#[inline]
pub fn i32_at(bytes: &[u8], at: usize) -> Option<i32> {
    array_at(bytes, at).map(i32::from_le_bytes)
}

/// Element `index` of a packed little-endian `i32` array (`None` past the end or on an
/// overflowing offset).
#[inline]
pub fn i32_element(bytes: &[u8], index: usize) -> Option<i32> {
    i32_at(bytes, index.checked_mul(4)?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_little_endian_and_refuses_short_or_overflowing_reads() {
        let b = [0x01, 0x02, 0x03, 0x04, 0xff, 0xff];
        assert_eq!(u16_at(&b, 0), Some(0x0201));
        assert_eq!(u32_at(&b, 0), Some(0x0403_0201));
        assert_eq!(i16_at(&b, 4), Some(-1));
        assert_eq!(i32_at(&b, 2), Some(0xffff_0403_u32 as i32));
        assert_eq!(u32_at(&b, 3), None);
        assert_eq!(u16_at(&b, usize::MAX), None);
        assert_eq!(i32_element(&b, 1), None);
        assert_eq!(i32_element(&b, usize::MAX / 2), None);
        assert_eq!(array_at::<0>(&b, 6), Some([]));
    }
}
