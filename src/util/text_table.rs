//! Plain-text tables for the terminal: each column as wide as its widest cell, so a long ranker
//! name (`model:/abs/path/to/checkpoint`) widens its column instead of pushing the rest apart.

/// Which side a column's cells line up on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Align {
    /// Text columns.
    Left,
    /// Number columns.
    Right,
}

/// A table being built: a header and rows of already formatted cells.
#[derive(Clone, Debug)]
pub struct TextTable {
    columns: Vec<(String, Align)>,
    rows: Vec<Vec<String>>,
}

/// Spaces between two columns.
const GAP: &str = "  ";

impl TextTable {
    /// A table with these column names and alignments.
    pub fn new(columns: &[(&str, Align)]) -> Self {
        Self { columns: columns.iter().map(|(n, a)| (n.to_string(), *a)).collect(), rows: Vec::new() }
    }

    /// Appends a row; missing cells are blank, cells past the last column are dropped.
    pub fn row(&mut self, cells: Vec<String>) {
        self.rows.push(cells);
    }

    /// The table, one line per row after the header line, each ending in a newline; no trailing
    /// spaces.
    pub fn render(&self) -> String {
        let width = |s: &str| s.chars().count();
        let widths: Vec<usize> = self
            .columns
            .iter()
            .enumerate()
            .map(|(i, (name, _))| {
                self.rows.iter().filter_map(|r| r.get(i)).map(|c| width(c)).chain([width(name)]).max().unwrap_or(0)
            })
            .collect();
        let line = |cells: &mut dyn Iterator<Item = &str>| -> String {
            let mut s = String::new();
            for (i, ((_, align), w)) in self.columns.iter().zip(&widths).enumerate() {
                let c = cells.next().unwrap_or("");
                if i > 0 {
                    s.push_str(GAP);
                }
                let pad = " ".repeat(w.saturating_sub(width(c)));
                match align {
                    Align::Left => {
                        s.push_str(c);
                        s.push_str(&pad);
                    }
                    Align::Right => {
                        s.push_str(&pad);
                        s.push_str(c);
                    }
                }
            }
            let mut s = s.trim_end().to_string();
            s.push('\n');
            s
        };
        let mut out = line(&mut self.columns.iter().map(|(n, _)| n.as_str()));
        for r in &self.rows {
            out += &line(&mut r.iter().map(|c| c.as_str()));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_widen_to_their_longest_cell() {
        let mut t = TextTable::new(&[("ranker", Align::Left), ("R@1", Align::Right), ("MAEΔc", Align::Right)]);
        t.row(vec!["model:/a/very/long/path".into(), "0.5".into(), "-".into()]);
        t.row(vec!["random".into(), "0.125".into()]);
        assert_eq!(
            t.render(),
            format!(
                "ranker{}R@1  MAEΔc\nmodel:/a/very/long/path    0.5      -\nrandom{}0.125\n",
                " ".repeat(21),
                " ".repeat(19)
            )
        );
    }
}
