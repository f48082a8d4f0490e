//! Load on the machine for the tests that must not care: busy-loop processes spinning on
//! the CPU until dropped.

use std::process::{Child, Command};

/// `n` processes spinning on the CPU until dropped.
pub struct Load(Vec<Child>);

impl Load {
    /// Starts `n` busy loops (`sh -c 'while :; do :; done'`).
    pub fn start(n: usize) -> Load {
        Load(
            (0..n)
                .map(|_| {
                    Command::new("sh")
                        .args(["-c", "while :; do :; done"])
                        .spawn()
                        .expect("sh starts")
                })
                .collect(),
        )
    }
}

impl Drop for Load {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}
