//! CSV files as typed rows: one serde struct per file layout, its columns taken from the struct.
//!
//! A row struct derives `Serialize`, `Deserialize` and `Default`; its field names are the
//! columns, and [`super::csv_fields`] says how a field is written where the csv crate's own form
//! is not the file's. Some files lead with columns named at run time (a sweep's cell, axis
//! values and replicate; see [`RowWriter`]); their names come with the file or from the caller.
//!
//! Reading checks the layout before any row: a missing, extra, renamed or misplaced column is a
//! one-line error naming the file and the column, and a cell that does not parse names the file,
//! line and column.

use anyhow::{Context, Result, anyhow, bail};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::marker::PhantomData;
use std::path::Path;

/// The column names of row type `T`, in field order.
pub fn header<T: Serialize + Default>() -> Result<Vec<String>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.serialize(T::default()).context("internal: a row type that cannot be a CSV row")?;
    let bytes = w.into_inner().map_err(|e| anyhow!("{e}"))?;
    let mut r = csv::ReaderBuilder::new().has_headers(false).from_reader(bytes.as_slice());
    let first = r.records().next().context("internal: a row type without columns")??;
    Ok(first.iter().map(String::from).collect())
}

/// Writes rows of `T`, each after `prefix` leading text columns: `prefix` values then the row's
/// fields make one record.
pub struct RowWriter<T> {
    w: csv::Writer<Vec<u8>>,
    prefix: usize,
    row: PhantomData<fn(&T)>,
}

impl<T: Serialize + Default> RowWriter<T> {
    /// A writer whose first record is the header: `prefix`, then `T`'s columns.
    pub fn new(prefix: &[String]) -> Result<Self> {
        let mut w = Self::headerless(prefix.len());
        let mut names = prefix.to_vec();
        names.extend(header::<T>()?);
        w.w.write_record(&names)?;
        Ok(w)
    }

    /// A writer of records only (no header row), each with `prefix` leading columns.
    pub fn headerless(prefix: usize) -> Self {
        Self { w: csv::WriterBuilder::new().has_headers(false).from_writer(Vec::new()), prefix, row: PhantomData }
    }

    /// Appends one record: the `prefix` values, then `row`.
    pub fn write(&mut self, prefix: &[String], row: &T) -> Result<()> {
        if prefix.len() != self.prefix {
            bail!("internal: {} leading columns for a file with {}", prefix.len(), self.prefix);
        }
        self.w.serialize((prefix, row))?;
        Ok(())
    }

    /// The file's bytes.
    pub fn finish(self) -> Result<Vec<u8>> {
        self.w.into_inner().map_err(|e| anyhow!("{e}"))
    }
}

/// A CSV of `rows` under `T`'s header (the header is written even when there are no rows).
pub fn to_csv<'a, T: Serialize + Default + 'a>(rows: impl IntoIterator<Item = &'a T>) -> Result<Vec<u8>> {
    let mut w = RowWriter::new(&[])?;
    for r in rows {
        w.write(&[], r)?;
    }
    w.finish()
}

/// Where the names of a file's columns come from when reading it.
#[derive(Clone, Copy, Debug)]
pub enum Columns<'a> {
    /// A header row that must be exactly these leading columns, then `T`'s.
    Header(&'a [String]),
    /// A header row of any leading columns (returned in [`Rows::prefix`]), then `T`'s.
    HeaderAnyPrefix,
    /// No header row: each record is these leading columns, then `T`'s, by position.
    Headerless(&'a [String]),
}

/// The rows of a file read by [`read_rows`].
#[derive(Clone, Debug, PartialEq)]
pub struct Rows<T> {
    /// Names of the leading columns.
    pub prefix: Vec<String>,
    /// Each record's leading values and its row.
    pub rows: Vec<(Vec<String>, T)>,
}

/// Reads a file of `T` rows (leading columns as `columns` says); see the module docs for the
/// checks.
pub fn read_rows<T: DeserializeOwned + Serialize + Default>(path: &Path, columns: Columns<'_>) -> Result<Rows<T>> {
    let shown = path.display().to_string();
    let own = header::<T>()?;
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(!matches!(columns, Columns::Headerless(_)))
        .flexible(true)
        .from_path(path)
        .with_context(|| format!("{shown}: cannot read"))?;
    let prefix: Vec<String> = match columns {
        Columns::Headerless(p) => p.to_vec(),
        Columns::Header(p) => {
            let found = rdr.headers().map_err(|e| anyhow!("{shown}: {e}"))?.clone();
            check_header(&shown, &found, &[p, &own].concat())?;
            p.to_vec()
        }
        Columns::HeaderAnyPrefix => {
            let found = rdr.headers().map_err(|e| anyhow!("{shown}: {e}"))?.clone();
            let lead: Vec<String> =
                found.iter().take(found.len().saturating_sub(own.len())).map(String::from).collect();
            check_header(&shown, &found, &[&lead[..], &own].concat())?;
            lead
        }
    };
    let names: Vec<String> = [&prefix[..], &own].concat();
    let own_header = csv::StringRecord::from(own.clone());
    let mut rows = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| anyhow!("{shown}: {e}"))?;
        let line = rec.position().map_or(0, |p| p.line());
        if rec.len() < names.len() {
            bail!(
                "{shown}:{line}: missing column `{}` ({} fields for {} columns)",
                names[rec.len()],
                rec.len(),
                names.len()
            );
        }
        if rec.len() > names.len() {
            bail!(
                "{shown}:{line}: unexpected field after column `{}` ({} fields for {} columns)",
                names[names.len() - 1],
                rec.len(),
                names.len()
            );
        }
        let fields: csv::StringRecord = rec.iter().skip(prefix.len()).collect();
        let row: T =
            fields.deserialize(Some(&own_header)).map_err(|e| cell_error::<T>(&shown, line, &own, &fields, e))?;
        rows.push((rec.iter().take(prefix.len()).map(String::from).collect(), row));
    }
    Ok(Rows { prefix, rows })
}

/// Reads a file with `T`'s header and nothing before it.
pub fn read_csv<T: DeserializeOwned + Serialize + Default>(path: &Path) -> Result<Vec<T>> {
    Ok(read_rows(path, Columns::Header(&[]))?.rows.into_iter().map(|(_, r)| r).collect())
}

/// Checks a header row against the expected column names.
fn check_header(shown: &str, found: &csv::StringRecord, expected: &[String]) -> Result<()> {
    let missing = expected.iter().find(|e| !found.iter().any(|f| f == e.as_str()));
    let extra = found.iter().find(|f| !expected.iter().any(|e| e == f));
    match (missing, extra) {
        (Some(m), Some(x)) => bail!("{shown}: missing column `{m}` (found `{x}` instead)"),
        (Some(m), None) => bail!("{shown}: missing column `{m}`"),
        (None, Some(x)) => bail!("{shown}: unexpected column `{x}`"),
        (None, None) => {}
    }
    if let Some((i, (f, e))) = found.iter().zip(expected).enumerate().find(|(_, (f, e))| f != e) {
        bail!("{shown}: column {} is `{f}` where `{e}` belongs", i + 1);
    }
    if found.len() != expected.len() {
        bail!("{shown}: {} columns where {} belong (a column named twice?)", found.len(), expected.len());
    }
    Ok(())
}

/// A row that does not parse, as `FILE:LINE: column `NAME`: ...`. The csv crate knows the column
/// of its own parse errors; for a field format's error it does not, so each field is tried alone
/// in an otherwise default row to find it.
fn cell_error<T: DeserializeOwned + Serialize + Default>(
    shown: &str,
    line: u64,
    own: &[String],
    fields: &csv::StringRecord,
    e: csv::Error,
) -> anyhow::Error {
    let csv::ErrorKind::Deserialize { err, .. } = e.kind() else { return anyhow!("{shown}:{line}: {e}") };
    let column = err.field().map(|i| i as usize).or_else(|| {
        let defaults = default_fields::<T>()?;
        let header = csv::StringRecord::from(own.to_vec());
        (0..fields.len()).find(|&i| {
            let probe: csv::StringRecord =
                defaults.iter().enumerate().map(|(j, d)| if j == i { &fields[i] } else { d }).collect();
            probe.deserialize::<T>(Some(&header)).is_err()
        })
    });
    match column {
        Some(i) => anyhow!(
            "{shown}:{line}: column `{}`: cannot read `{}` ({})",
            own.get(i).map_or("?", |s| s.as_str()),
            fields.get(i).unwrap_or(""),
            err.kind()
        ),
        None => anyhow!("{shown}:{line}: {}", err.kind()),
    }
}

/// The fields of `T::default()` as text.
fn default_fields<T: Serialize + Default>() -> Option<csv::StringRecord> {
    let mut w = RowWriter::<T>::headerless(0);
    w.write(&[], &T::default()).ok()?;
    let bytes = w.finish().ok()?;
    csv::ReaderBuilder::new().has_headers(false).from_reader(bytes.as_slice()).records().next()?.ok()
}

/// Test helper: `rows` written, read back and written again give the same rows and bytes.
#[cfg(test)]
pub(crate) fn assert_round_trip<T>(rows: &[T])
where
    T: DeserializeOwned + Serialize + Default + PartialEq + std::fmt::Debug,
{
    let t = tempfile::tempdir().expect("temp dir");
    let p = t.path().join("rows.csv");
    let bytes = to_csv(rows).expect("write");
    std::fs::write(&p, &bytes).expect("write file");
    let back: Vec<T> = read_csv(&p).expect("read");
    assert_eq!(back, rows, "read back");
    assert_eq!(to_csv(&back).expect("rewrite"), bytes, "rewritten");
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::util::csv_fields;
    use serde::Deserialize;

    #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
    struct Row {
        name: String,
        #[serde(with = "csv_fields::fixed3")]
        x: f64,
        #[serde(with = "csv_fields::opt_fixed6")]
        y: Option<f64>,
        #[serde(with = "csv_fields::bit")]
        flag: bool,
        #[serde(with = "csv_fields::ids")]
        ids: Vec<u32>,
    }

    fn rows() -> Vec<Row> {
        vec![
            Row { name: "a,b".into(), x: 0.5, y: Some(0.25), flag: true, ids: vec![3, 1] },
            Row { name: "c".into(), x: -1.0, y: None, flag: false, ids: vec![] },
        ]
    }

    #[test]
    fn rows_round_trip_with_their_formats() {
        let t = tempfile::tempdir().unwrap();
        let p = t.path().join("r.csv");
        let bytes = to_csv(&rows()).unwrap();
        assert_eq!(
            String::from_utf8(bytes.clone()).unwrap(),
            "name,x,y,flag,ids\n\"a,b\",0.500,0.250000,1,3;1\nc,-1.000,,0,\n"
        );
        std::fs::write(&p, &bytes).unwrap();
        assert_eq!(read_csv::<Row>(&p).unwrap(), rows());
        assert_eq!(to_csv::<Row>(&[]).unwrap(), b"name,x,y,flag,ids\n");
    }

    #[test]
    fn leading_columns_are_written_and_read_back() {
        let t = tempfile::tempdir().unwrap();
        let lead = vec!["cell".to_string(), "axis".to_string()];
        let mut w = RowWriter::new(&lead).unwrap();
        let mut plain = RowWriter::headerless(2);
        for (i, r) in rows().iter().enumerate() {
            let values = vec![i.to_string(), "v".to_string()];
            w.write(&values, r).unwrap();
            plain.write(&values, r).unwrap();
        }
        assert!(w.write(&[], &rows()[0]).is_err(), "wrong number of leading values");
        let (p, q) = (t.path().join("h.csv"), t.path().join("n.csv"));
        std::fs::write(&p, w.finish().unwrap()).unwrap();
        std::fs::write(&q, plain.finish().unwrap()).unwrap();
        let want: Vec<(Vec<String>, Row)> =
            rows().into_iter().enumerate().map(|(i, r)| (vec![i.to_string(), "v".to_string()], r)).collect();
        assert_eq!(read_rows::<Row>(&p, Columns::Header(&lead)).unwrap().rows, want);
        let any = read_rows::<Row>(&p, Columns::HeaderAnyPrefix).unwrap();
        assert_eq!((any.prefix, any.rows), (lead.clone(), want.clone()));
        assert_eq!(read_rows::<Row>(&q, Columns::Headerless(&lead)).unwrap().rows, want);
    }

    #[test]
    fn bad_layouts_name_the_file_and_column() {
        let t = tempfile::tempdir().unwrap();
        let p = t.path().join("bad.csv");
        let err = |text: &str| {
            std::fs::write(&p, text).unwrap();
            let e = read_csv::<Row>(&p).unwrap_err().to_string();
            assert!(e.starts_with(&p.display().to_string()) && !e.contains('\n'), "{e}");
            e
        };
        assert!(err("name,x,y,flag\nc,1,,0\n").contains("missing column `ids`"));
        assert!(err("name,x,yy,flag,ids\nc,1,,0,\n").contains("missing column `y` (found `yy` instead)"));
        assert!(err("name,x,y,flag,ids,z\nc,1,,0,,\n").contains("unexpected column `z`"));
        assert!(err("name,y,x,flag,ids\nc,1,,0,\n").contains("column 2 is `y` where `x` belongs"));
        assert!(err("name,x,y,flag,ids\nc,high,,0,\n").contains(":2: column `x`: cannot read `high`"));
        assert!(err("name,x,y,flag,ids\nc,1,,2,\n").contains(":2: column `flag`"));
        assert!(err("name,x,y,flag,ids\nc,1,,0\n").contains(":2: missing column `ids`"));
        assert!(err("").contains("missing column `name`"));
        std::fs::write(&p, "c,1,,0,,9\n").unwrap();
        let e = read_rows::<Row>(&p, Columns::Headerless(&[])).unwrap_err().to_string();
        assert!(e.contains(":1: unexpected field after column `ids`"), "{e}");
    }
}
