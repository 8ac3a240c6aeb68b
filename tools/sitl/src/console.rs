//! The launcher's console lines.
//!
//! A run outlives its console: `uam sitl | head`, a closed terminal or a
//! dropped SSH session closes stdout, and `println!` then panics, which
//! would stop every process of the stack in the middle of the mission and
//! leave no report. [`say!`](crate::say) writes a line and ignores a write
//! that fails; the run goes on, and its results are in the run folder.

use std::io::Write;

/// Writes one line to stdout; a closed or failing stdout is ignored.
pub fn line(args: std::fmt::Arguments<'_>) {
    write_line(&mut std::io::stdout().lock(), args);
}

/// Writes `args` to stdout without a newline and flushes it (a status
/// line rewritten in place); a closed or failing stdout is ignored.
pub fn part(args: std::fmt::Arguments<'_>) {
    let mut out = std::io::stdout().lock();
    let _ = out.write_fmt(args).and_then(|()| out.flush());
}

/// Writes `args` and a newline to `out`, ignoring a failed write.
fn write_line(out: &mut impl Write, args: std::fmt::Arguments<'_>) {
    let _ = out.write_fmt(args).and_then(|()| out.write_all(b"\n"));
}

/// `println!` that never panics: see the [module](crate::console) doc.
#[macro_export]
macro_rules! say {
    () => {
        $crate::console::line(format_args!(""))
    };
    ($($arg:tt)*) => {
        $crate::console::line(format_args!($($arg)*))
    };
}

/// `print!` that never panics: see the [module](crate::console) doc.
#[macro_export]
macro_rules! say_part {
    ($($arg:tt)*) => {
        $crate::console::part(format_args!($($arg)*))
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A stdout whose reader has gone.
    struct Closed;
    impl Write for Closed {
        fn write(&mut self, _: &[u8]) -> std::io::Result<usize> {
            Err(std::io::ErrorKind::BrokenPipe.into())
        }
        fn flush(&mut self) -> std::io::Result<()> {
            Err(std::io::ErrorKind::BrokenPipe.into())
        }
    }

    #[test]
    fn a_line_goes_out_whole_and_a_closed_stdout_is_ignored() {
        let mut buf = Vec::new();
        write_line(&mut buf, format_args!("{} of {}", 1, 2));
        write_line(&mut buf, format_args!(""));
        assert_eq!(buf, b"1 of 2\n\n");
        // println! would panic here ("failed printing to stdout").
        write_line(&mut Closed, format_args!("t {:5.1} s", 8.0));
    }
}
