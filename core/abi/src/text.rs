//! Strings that cross the C boundary without allocation.

/// A borrowed UTF-8 string with `'static` lifetime on the plugin side (names, units, docs).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct StrRef {
    pub ptr: *const u8,
    pub len: usize,
}

// SAFETY: a StrRef only ever points at immutable `'static` string data.
unsafe impl Sync for StrRef {}
unsafe impl Send for StrRef {}

impl StrRef {
    /// Wraps a static string; usable in `const` and `static` items.
    pub const fn new(s: &'static str) -> Self {
        Self {
            ptr: s.as_ptr(),
            len: s.len(),
        }
    }

    /// The string, or `"<invalid utf-8>"` if the bytes are not UTF-8.
    ///
    /// # Safety
    /// `ptr` must point at `len` readable bytes that live as long as `'a`.
    pub unsafe fn as_str<'a>(&self) -> &'a str {
        if self.ptr.is_null() {
            return "";
        }
        // SAFETY: guaranteed by the caller.
        let bytes = unsafe { core::slice::from_raw_parts(self.ptr, self.len) };
        core::str::from_utf8(bytes).unwrap_or("<invalid utf-8>")
    }
}

/// Capacity of an [`ErrorText`] message in bytes.
pub const ERROR_TEXT_CAPACITY: usize = 120;

/// A fixed-size, host-owned error message filled by the plugin (truncated at a char boundary).
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct ErrorText {
    pub len: u32,
    pub bytes: [u8; ERROR_TEXT_CAPACITY],
}

impl Default for ErrorText {
    fn default() -> Self {
        Self {
            len: 0,
            bytes: [0; ERROR_TEXT_CAPACITY],
        }
    }
}

impl ErrorText {
    /// Replaces the message, truncating to the capacity without splitting a character.
    pub fn set(&mut self, msg: &str) {
        let mut n = msg.len().min(ERROR_TEXT_CAPACITY);
        while !msg.is_char_boundary(n) {
            n -= 1;
        }
        self.bytes[..n].copy_from_slice(&msg.as_bytes()[..n]);
        self.len = n as u32;
    }

    /// The message; empty if none was set.
    pub fn as_str(&self) -> &str {
        let n = (self.len as usize).min(ERROR_TEXT_CAPACITY);
        core::str::from_utf8(&self.bytes[..n]).unwrap_or("<invalid utf-8>")
    }
}

impl core::fmt::Write for ErrorText {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let used = self.len as usize;
        let room = ERROR_TEXT_CAPACITY - used;
        let mut n = s.len().min(room);
        while !s.is_char_boundary(n) {
            n -= 1;
        }
        self.bytes[used..used + n].copy_from_slice(&s.as_bytes()[..n]);
        self.len += n as u32;
        Ok(())
    }
}
