//! Words in the lines people read: a count with its noun in the right number.

/// `n` and `noun`, plural unless `n` is 1: "1 touchdown contact", "3 touchdown contacts",
/// "0 trips" (nouns of this tool take an `s`).
pub fn count(n: impl Into<u64>, noun: &str) -> String {
    let n = n.into();
    if n == 1 {
        format!("1 {noun}")
    } else {
        format!("{n} {noun}s")
    }
}

#[cfg(test)]
mod tests {
    use super::count;

    #[test]
    fn one_is_singular_the_rest_plural() {
        assert_eq!(count(1u64, "touchdown contact"), "1 touchdown contact");
        assert_eq!(count(0u64, "trip"), "0 trips");
        assert_eq!(count(2u32, "substep"), "2 substeps");
    }
}
