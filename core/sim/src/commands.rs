//! The per-tick validity check of the swarm's commands, as one branch-free pass.
//!
//! A command is valid when its mode is one the original defines (1..=8) and all 12 rows are
//! finite ([`UpperCommand::is_finite`]). The world checks every command at every upper tick;
//! this pass decides "all valid" without a branch per row, and only when it says no does the
//! world look at each command (to hover the bad ones and name the first).

use coflyers_abi::UpperCommand;

use coflyers_fastmath::{Simd, multiversion};

/// 64-bit words per command: the mode and reserved `u32`s, then the 12 rows.
const WORDS: usize = 13;
const _: () = assert!(std::mem::size_of::<UpperCommand>() == WORDS * 8);
const _: () = assert!(std::mem::align_of::<UpperCommand>() == 8);

/// The exponent field of an `f64`.
const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
/// One unit of the exponent field: added to an all-ones exponent it carries into bit 63.
const EXPONENT_ONE: u64 = 1 << 52;

/// True if every command has a known mode and finite rows (false may also mean only that the
/// reserved word looks like a non-finite number; the per-command check then finds nothing).
pub(crate) fn all_valid(simd: Simd, commands: &[UpperCommand]) -> bool {
    // SAFETY: `UpperCommand` is `repr(C)`, 104 bytes with 8-byte alignment and no padding
    // (two u32 then 12 f64, asserted above), so its memory is 13 initialised u64 words, and
    // every bit pattern is a valid u64.
    let words = unsafe {
        std::slice::from_raw_parts(commands.as_ptr().cast::<u64>(), commands.len() * WORDS)
    };
    nonfinite_bits_simd(simd, words) == 0 && modes_known(commands)
}

/// Bit 63 set iff some word, read as an `f64`, is an infinity or a NaN (exponent all ones):
/// `(w & EXPONENT) + EXPONENT_ONE` carries into bit 63 exactly then. Integer OR reassociates,
/// so the loop vectorises.
#[inline(always)]
fn nonfinite_bits(words: &[u64]) -> u64 {
    words
        .iter()
        .fold(0, |acc, w| acc | ((w & EXPONENT) + EXPONENT_ONE))
        & (1 << 63)
}

multiversion! {
    /// [`nonfinite_bits`] in the copy for `simd`.
    fn nonfinite_bits_simd(words: &[u64]) -> u64 => nonfinite_bits
}

/// Every mode is 1..=8 ([`coflyers_abi::ControlMode::is_known`]), tested without branches.
fn modes_known(commands: &[UpperCommand]) -> bool {
    commands
        .iter()
        .fold(0u32, |acc, c| acc | u32::from(!c.mode.is_known()))
        == 0
}

#[cfg(test)]
mod tests {
    use super::*;
    use coflyers_abi::ControlMode;

    #[test]
    fn agrees_with_the_per_command_check() {
        let good = UpperCommand {
            mode: ControlMode::VELOCITY,
            position_m: [1.0, -2.0, f64::MAX],
            velocity_mps: [f64::MIN_POSITIVE / 4.0, -0.0, 1e300],
            ..UpperCommand::default()
        };
        for simd in Simd::available() {
            for n in [0usize, 1, 7, 300] {
                let mut cmds = vec![good; n];
                assert!(all_valid(simd, &cmds), "{simd:?} {n}");
                for i in 0..n {
                    for row in 0..12 {
                        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
                            let mut r = good.rows();
                            r[row] = bad;
                            cmds[i] = UpperCommand::from_rows(good.mode, &r);
                            assert!(!cmds[i].is_finite());
                            assert!(!all_valid(simd, &cmds), "{simd:?} {n} {i} {row}");
                        }
                    }
                    for mode in [0, 9, u32::MAX] {
                        cmds[i] = UpperCommand {
                            mode: ControlMode(mode),
                            ..good
                        };
                        assert!(!all_valid(simd, &cmds), "{simd:?} mode {mode}");
                    }
                    cmds[i] = good;
                }
            }
        }
    }
}
