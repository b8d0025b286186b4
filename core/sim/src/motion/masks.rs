//! Upper control mode → bottom-level bit mask (the original's `*_mode_upper2bottom` tables).

use coflyers_abi::ControlMode;

/// Which parts of an upper command a bottom controller uses.
///
/// Bits: 0 horizontal position loop, 1 horizontal velocity feed-forward, 2 horizontal
/// acceleration feed-forward, 3 vertical position loop, 4 vertical velocity feed-forward,
/// 5 vertical acceleration feed-forward.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BottomMask(pub u8);

impl BottomMask {
    /// Modes 2–5 (takeoff, hover, land, position): position and height loops.
    pub const POSITION: Self = Self(0b001001);
    /// Mode 6: 3-D velocity feed-forward.
    pub const VELOCITY: Self = Self(0b010010);
    /// Mode 7: horizontal velocity feed-forward, height loop.
    pub const VELOCITY_HORIZONTAL: Self = Self(0b001010);
    /// Mode 8: acceleration feed-forward (point mass and quadcopter only).
    pub const ACCELERATION: Self = Self(0b100100);

    /// Bit 0: horizontal position loop (the quadcopter's yaw hold too).
    #[inline]
    pub fn h_pos(self) -> bool {
        self.0 & 1 != 0
    }
    /// Bit 1: horizontal velocity feed-forward (the quadcopter's yaw-rate feed-forward too).
    #[inline]
    pub fn h_vel(self) -> bool {
        self.0 & 2 != 0
    }
    /// Bit 2: horizontal acceleration feed-forward.
    #[inline]
    pub fn h_acc(self) -> bool {
        self.0 & 4 != 0
    }
    /// Bit 3: vertical position loop.
    #[inline]
    pub fn v_pos(self) -> bool {
        self.0 & 8 != 0
    }
    /// Bit 4: vertical velocity feed-forward.
    #[inline]
    pub fn v_vel(self) -> bool {
        self.0 & 16 != 0
    }
    /// Bit 5: vertical acceleration feed-forward.
    #[inline]
    pub fn v_acc(self) -> bool {
        self.0 & 32 != 0
    }

    /// The mask of a known upper mode, or `None` for a mode the model does not define.
    ///
    /// Modes 2..=8 are known; `acceleration_allowed = false` (point mass + rotation, whose
    /// table lacks mode 8) makes mode 8 unknown as well. Callers treat unknown modes as a
    /// hold in place (see each model's `bottom_control`).
    pub fn for_mode(mode: ControlMode, acceleration_allowed: bool) -> Option<Self> {
        match mode.0 {
            2..=5 => Some(Self::POSITION),
            6 => Some(Self::VELOCITY),
            7 => Some(Self::VELOCITY_HORIZONTAL),
            8 if acceleration_allowed => Some(Self::ACCELERATION),
            _ => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_matches_the_original() {
        let m = |k| BottomMask::for_mode(ControlMode(k), true).map(|m| m.0);
        assert_eq!(m(1), None);
        for k in 2..=5 {
            assert_eq!(m(k), Some(0b001001));
        }
        assert_eq!(m(6), Some(0b010010));
        assert_eq!(m(7), Some(0b001010));
        assert_eq!(m(8), Some(0b100100));
        assert_eq!(m(9), None);
        assert_eq!(BottomMask::for_mode(ControlMode(8), false), None);
        let b = BottomMask::VELOCITY_HORIZONTAL;
        assert!(!b.h_pos() && b.h_vel() && !b.h_acc() && b.v_pos() && !b.v_vel() && !b.v_acc());
    }
}
