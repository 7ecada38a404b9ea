//! "Did you mean ...?": the valid name closest to a misspelt one, for every message that
//! lists choices (scene keys, pass names, clip names).

/// The valid key closest to a misspelt one, if any is close enough to be a likely typo.
pub(crate) fn closest<'a>(wrong: &str, valid: &[&'a str]) -> Option<&'a str> {
    valid
        .iter()
        .map(|k| (strsim::damerau_levenshtein(wrong, k), *k))
        .filter(|(d, k)| *d <= 2.max(k.len() / 3))
        .min_by_key(|(d, _)| *d)
        .map(|(_, k)| k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_the_nearest_key() {
        assert_eq!(closest("sppp", &["spp", "seed", "max_depth"]), Some("spp"));
        assert_eq!(closest("resolutoin", &["path", "resolution", "fps"]), Some("resolution"));
        assert_eq!(closest("zzzzzz", &["spp", "seed"]), None);
    }
}
