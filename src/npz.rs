//! Reading `.npz` archives (NumPy's zip of `.npy` arrays) with errors that name the file, the
//! field and the problem, accepting the dtypes that real files use (f32 or f64 for reals; any
//! integer width for indices) and refusing NaN and infinities.

use ndarray::{ArrayD, IxDyn};
use ndarray_npy::{NpzReader, ReadNpzError};
use std::fs::File;
use std::io::{Read, Seek};
use std::path::{Path, PathBuf};

/// Anything an archive can be read from (a file, bytes embedded in the binary).
pub trait ReadSeek: Read + Seek + Send {}
impl<T: Read + Seek + Send> ReadSeek for T {}

/// An error reading an `.npz` file.
#[derive(Debug, thiserror::Error)]
pub enum NpzError {
    /// The file could not be opened or is not a zip archive (a truncated file ends up here).
    #[error("{path}: cannot read as .npz: {problem}")]
    Open {
        /// The archive.
        path: PathBuf,
        /// What went wrong.
        problem: String,
    },
    /// A required array is not in the archive.
    #[error("{path}: missing array `{field}`")]
    Missing {
        /// The archive.
        path: PathBuf,
        /// The array that is missing.
        field: String,
    },
    /// An array is present but unusable: wrong dtype, wrong shape, non-finite values, truncated
    /// data, indices out of range.
    #[error("{path}: array `{field}`: {problem}")]
    Field {
        /// The archive.
        path: PathBuf,
        /// The array.
        field: String,
        /// What is wrong with it.
        problem: String,
    },
}

/// Where an archive's bytes come from, so that it can be opened a second time to inspect
/// entry headers before ndarray-npy allocates what they claim.
enum Source {
    File(PathBuf),
    Bytes(&'static [u8]),
}

impl Source {
    fn open(&self) -> std::io::Result<Box<dyn ReadSeek>> {
        Ok(match self {
            Source::File(p) => Box::new(File::open(p)?),
            Source::Bytes(b) => Box::new(std::io::Cursor::new(*b)),
        })
    }
}

/// An open `.npz` archive.
pub struct Npz {
    path: PathBuf,
    source: Source,
    reader: NpzReader<Box<dyn ReadSeek>>,
    names: Vec<String>,
}

impl Npz {
    /// Opens an archive and lists its arrays.
    pub fn open(path: &Path) -> Result<Self, NpzError> {
        Self::from_source(path, Source::File(path.to_path_buf()))
    }

    /// Reads an archive held in memory; `name` stands for its path in messages.
    pub fn from_bytes(name: &Path, bytes: &'static [u8]) -> Result<Self, NpzError> {
        Self::from_source(name, Source::Bytes(bytes))
    }

    fn from_source(path: &Path, source: Source) -> Result<Self, NpzError> {
        let open_err = |problem: String| NpzError::Open { path: path.to_path_buf(), problem };
        let reader = source.open().map_err(|e| open_err(e.to_string()))?;
        let mut reader = NpzReader::new(reader).map_err(|e| open_err(e.to_string()))?;
        let names = reader
            .names()
            .map_err(|e| open_err(e.to_string()))?
            .into_iter()
            .map(|n| n.trim_end_matches(".npy").to_string())
            .collect();
        Ok(Self { path: path.to_path_buf(), source, reader, names })
    }

    /// The archive's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Whether the archive holds an array of this name.
    pub fn has(&self, field: &str) -> bool {
        self.names.iter().any(|n| n == field)
    }

    /// An error about one field of this archive.
    pub fn field_error(&self, field: &str, problem: impl Into<String>) -> NpzError {
        NpzError::Field {
            path: self.path.clone(),
            field: field.to_string(),
            problem: problem.into(),
        }
    }

    fn missing(&self, field: &str) -> NpzError {
        NpzError::Missing { path: self.path.clone(), field: field.to_string() }
    }

    fn read_as<T: ndarray_npy::ReadableElement>(
        &mut self,
        field: &str,
    ) -> Result<ArrayD<T>, ReadNpzError> {
        self.reader.by_name::<ndarray::OwnedRepr<T>, IxDyn>(field)
    }

    /// Refuses an entry whose header claims more data than the entry holds: ndarray-npy
    /// allocates the claimed size before reading, so a corrupt or hostile header would otherwise
    /// abort the process for lack of memory.
    fn check_claimed_size(&self, field: &str) -> Result<(), NpzError> {
        let problem = |p: String| self.field_error(field, p);
        let reader = self.source.open().map_err(|e| problem(e.to_string()))?;
        let mut zip = zip::ZipArchive::new(reader).map_err(|e| problem(e.to_string()))?;
        let name = if zip.index_for_name(&format!("{field}.npy")).is_some() {
            format!("{field}.npy")
        } else {
            field.to_string()
        };
        let mut entry = zip.by_name(&name).map_err(|e| problem(format!("cannot be read ({e})")))?;
        let stored = entry.size();
        let mut head = [0u8; 10];
        entry.read_exact(&mut head).map_err(|_| problem("is truncated (no .npy header)".into()))?;
        if &head[..6] != b"\x93NUMPY" {
            return Err(problem("is not a .npy array".into()));
        }
        let (header_len, mut prefix) = if head[6] == 1 {
            (u16::from_le_bytes([head[8], head[9]]) as usize, 10)
        } else {
            let mut more = [0u8; 2];
            entry.read_exact(&mut more).map_err(|_| problem("is truncated".into()))?;
            (u32::from_le_bytes([head[8], head[9], more[0], more[1]]) as usize, 12)
        };
        if header_len > 1 << 16 {
            return Err(problem(format!("has an implausible header of {header_len} bytes")));
        }
        let mut header = vec![0u8; header_len];
        entry.read_exact(&mut header).map_err(|_| problem("is truncated (header)".into()))?;
        prefix += header_len;
        let header = String::from_utf8_lossy(&header);
        let item: u64 = header
            .split("'descr':")
            .nth(1)
            .and_then(|d| d.trim_start().trim_start_matches('\'').get(2..))
            .and_then(|d| d.split('\'').next())
            .and_then(|n| n.parse().ok())
            .unwrap_or(1);
        let shape = header.split("'shape':").nth(1).and_then(|s| s.split(')').next());
        let mut count: u64 = 1;
        for dim in shape.unwrap_or("").trim_start_matches([' ', '(']).split(',') {
            let dim = dim.trim();
            if dim.is_empty() {
                continue;
            }
            let n: u64 = dim.parse().map_err(|_| problem(format!("has a bad shape `{dim}`")))?;
            count = count.saturating_mul(n);
        }
        let claimed = count.saturating_mul(item);
        if claimed > stored.saturating_sub(prefix as u64) {
            return Err(problem(format!(
                "its header claims {count} values ({claimed} bytes) but the file holds {} bytes",
                stored.saturating_sub(prefix as u64)
            )));
        }
        Ok(())
    }

    /// Reads a real array as f32 (from f32 or f64), checks its shape against `shape` (`None` is
    /// any length on that axis) and that every value is finite.
    pub fn f32(&mut self, field: &str, shape: &[Option<usize>]) -> Result<ArrayD<f32>, NpzError> {
        if !self.has(field) {
            return Err(self.missing(field));
        }
        self.check_claimed_size(field)?;
        let array = match self.read_as::<f32>(field) {
            Ok(a) => a,
            Err(first) => match self.read_as::<f64>(field) {
                Ok(a) => a.mapv(|v| v as f32),
                Err(_) => return Err(self.field_error(field, describe(first, "a float array"))),
            },
        };
        self.check_shape(field, array.shape(), shape)?;
        if let Some(i) = array.iter().position(|v| !v.is_finite()) {
            return Err(self.field_error(
                field,
                format!(
                    "holds a non-finite value ({}) at flat index {i}",
                    array.as_slice_memory_order().map_or(f32::NAN, |s| s[i])
                ),
            ));
        }
        Ok(array)
    }

    /// Reads an integer array of any width as i64 and checks its shape.
    pub fn i64(&mut self, field: &str, shape: &[Option<usize>]) -> Result<ArrayD<i64>, NpzError> {
        if !self.has(field) {
            return Err(self.missing(field));
        }
        self.check_claimed_size(field)?;
        let first = match self.read_as::<i64>(field) {
            Ok(a) => return self.checked(field, a, shape),
            Err(e) => e,
        };
        macro_rules! try_as {
            ($t:ty) => {
                if let Ok(a) = self.read_as::<$t>(field) {
                    return self.checked(field, a.mapv(|v| v as i64), shape);
                }
            };
        }
        try_as!(i32);
        try_as!(u32);
        try_as!(u16);
        try_as!(i16);
        try_as!(u8);
        try_as!(i8);
        if let Ok(a) = self.read_as::<u64>(field) {
            // Some writers store -1 as u64::MAX (SMPL-X's kintree_table is uint32/uint64).
            return self.checked(field, a.mapv(|v| v as i64), shape);
        }
        Err(self.field_error(field, describe(first, "an integer array")))
    }

    fn checked(
        &self,
        field: &str,
        a: ArrayD<i64>,
        shape: &[Option<usize>],
    ) -> Result<ArrayD<i64>, NpzError> {
        self.check_shape(field, a.shape(), shape)?;
        Ok(a)
    }

    fn check_shape(
        &self,
        field: &str,
        got: &[usize],
        want: &[Option<usize>],
    ) -> Result<(), NpzError> {
        let fits =
            got.len() == want.len() && got.iter().zip(want).all(|(g, w)| w.is_none_or(|w| w == *g));
        if fits {
            Ok(())
        } else {
            let want: Vec<String> =
                want.iter().map(|w| w.map_or("*".to_string(), |w| w.to_string())).collect();
            Err(self
                .field_error(field, format!("has shape {got:?}, expected ({})", want.join(", "))))
        }
    }
}

fn describe(e: ReadNpzError, wanted: &str) -> String {
    match e {
        ReadNpzError::Npy(ndarray_npy::ReadNpyError::WrongDescriptor(d)) => {
            format!("has dtype {d}, expected {wanted}")
        }
        other => format!("cannot be read ({other})"),
    }
}

/// Converts an index array into u32 indices checked against `bound` (exclusive).
pub fn indices_u32(
    npz: &Npz,
    field: &str,
    values: &ArrayD<i64>,
    bound: usize,
) -> Result<Vec<u32>, NpzError> {
    values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            if v < 0 || v as u64 >= bound as u64 {
                Err(npz.field_error(
                    field,
                    format!("index {v} at flat position {i} is out of range 0..{bound}"),
                ))
            } else {
                Ok(v as u32)
            }
        })
        .collect()
}
