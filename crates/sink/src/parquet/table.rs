//! One Parquet table written as the run goes: rows are buffered in Arrow builders, every
//! `batch_rows` rows become one record batch and one row group, and the file lives under a
//! temporary name in the target directory until [`TableWriter::finish`] fsyncs it and
//! renames it to its final name. Dropping an unfinished writer removes the temporary file.

use super::{ExportError, ParquetOptions, TableSummary};
use arrow::array::{
    ArrayRef, BooleanBuilder, Float64Builder, Int32Builder, Int64Builder, ListBuilder,
    StringBuilder,
};
use arrow::datatypes::{DataType, Field, Schema, SchemaRef};
use arrow::record_batch::RecordBatch;
use parquet::arrow::ArrowWriter;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{WriterProperties, WriterPropertiesBuilder};
use parquet::schema::types::ColumnPath;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

/// An Arrow builder for one column.
enum Column {
    F64(Float64Builder),
    I64(Int64Builder),
    I32(Int32Builder),
    Bool(BooleanBuilder),
    Str(StringBuilder),
    ListF64(ListBuilder<Float64Builder>),
}

impl Column {
    fn for_field(f: &Field) -> Result<Self, ExportError> {
        Ok(match f.data_type() {
            DataType::Float64 => Column::F64(Float64Builder::new()),
            DataType::Int64 => Column::I64(Int64Builder::new()),
            DataType::Int32 => Column::I32(Int32Builder::new()),
            DataType::Boolean => Column::Bool(BooleanBuilder::new()),
            DataType::Utf8 => Column::Str(StringBuilder::new()),
            DataType::List(item) if item.data_type() == &DataType::Float64 => {
                Column::ListF64(ListBuilder::new(Float64Builder::new()).with_field(item.clone()))
            }
            other => {
                return Err(ExportError::Schema(format!(
                    "column {}: unsupported type {other}",
                    f.name()
                )));
            }
        })
    }

    fn finish(&mut self) -> ArrayRef {
        match self {
            Column::F64(b) => Arc::new(b.finish()),
            Column::I64(b) => Arc::new(b.finish()),
            Column::I32(b) => Arc::new(b.finish()),
            Column::Bool(b) => Arc::new(b.finish()),
            Column::Str(b) => Arc::new(b.finish()),
            Column::ListF64(b) => Arc::new(b.finish()),
        }
    }
}

/// A cursor over the columns of one row: call one typed method per column, in schema
/// order. A value of the wrong type marks the row bad (reported by [`TableWriter::push`]).
pub struct Row<'a> {
    cols: &'a mut [Column],
    i: usize,
    bad: bool,
}

macro_rules! cell {
    ($(#[$doc:meta])* $name:ident, $t:ty, $variant:ident, |$b:ident, $v:ident| $body:expr) => {
        $(#[$doc])*
        pub fn $name(&mut self, $v: $t) -> &mut Self {
            match self.cols.get_mut(self.i) {
                Some(Column::$variant($b)) => $body,
                _ => self.bad = true,
            }
            self.i += 1;
            self
        }
    };
}

impl Row<'_> {
    cell!(
        /// A float.
        f64, f64, F64, |b, v| b.append_value(v)
    );
    cell!(
        /// A nullable float.
        opt_f64, Option<f64>, F64, |b, v| b.append_option(v)
    );
    cell!(
        /// A 64-bit integer.
        i64, i64, I64, |b, v| b.append_value(v)
    );
    cell!(
        /// A nullable 64-bit integer.
        opt_i64, Option<i64>, I64, |b, v| b.append_option(v)
    );
    cell!(
        /// A 32-bit integer.
        i32, i32, I32, |b, v| b.append_value(v)
    );
    cell!(
        /// A boolean.
        bool, bool, Bool, |b, v| b.append_value(v)
    );
    cell!(
        /// A string.
        str, &str, Str, |b, v| b.append_value(v)
    );
    cell!(
        /// A nullable string.
        opt_str, Option<&str>, Str, |b, v| b.append_option(v)
    );
    cell!(
        /// A list of floats.
        list_f64, &[f64], ListF64, |b, v| {
            b.values().append_slice(v);
            b.append(true)
        }
    );
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

/// A file under a temporary name that is removed on drop unless persisted.
struct TempFile {
    path: PathBuf,
    keep: bool,
}

impl Drop for TempFile {
    fn drop(&mut self) {
        if !self.keep {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// The temporary name of `final_path`: hidden, same directory, ending in `.tmp`, unique
/// per process and writer, so no reader globbing `*.parquet` ever sees it.
fn temp_name(final_path: &Path) -> PathBuf {
    let name = final_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    final_path.with_file_name(format!(".{name}.{}.{n}.tmp", std::process::id()))
}

/// Fsyncs a directory so a rename inside it is durable (best effort off Unix).
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

/// Writes `bytes` to `path` atomically: a temporary name in the same directory, fsync,
/// rename, fsync of the directory.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    use std::io::Write;
    let mut tmp = TempFile {
        path: temp_name(path),
        keep: false,
    };
    let mut f = File::create(&tmp.path)?;
    f.write_all(bytes)?;
    f.sync_all()?;
    drop(f);
    std::fs::rename(&tmp.path, path)?;
    tmp.keep = true;
    sync_dir(
        path.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new(".")),
    )
}

/// Dictionary encoding for the columns whose values repeat (strings and 32-bit codes: lane
/// names, verdicts, segments, steps), none for the rest. Measured values (f64, lists of
/// f64) and times (i64) hardly ever repeat, so a dictionary only hashes every value and
/// stores it twice (the dictionary and its index); without it the full default job on
/// `recordings/paper-7dof.mcap` writes its tables in less time and less space. The parquet
/// writer gives booleans no dictionary either way.
fn dictionary_columns(schema: &Schema, props: WriterPropertiesBuilder) -> WriterPropertiesBuilder {
    schema
        .fields()
        .iter()
        .filter(|f| matches!(f.data_type(), DataType::Utf8 | DataType::Int32))
        .fold(props.set_dictionary_enabled(false), |props, f| {
            props.set_column_dictionary_enabled(ColumnPath::from(f.name().as_str()), true)
        })
}

/// One Parquet table being written.
pub struct TableWriter {
    name: String,
    final_path: PathBuf,
    tmp: TempFile,
    schema: SchemaRef,
    writer: Option<ArrowWriter<File>>,
    cols: Vec<Column>,
    pending: usize,
    rows: u64,
    batch_rows: usize,
    failed: bool,
}

impl TableWriter {
    /// Starts `final_path` (written under a temporary name until [`Self::finish`]), with
    /// `metadata` as the file's key-value metadata (also the Arrow schema's metadata).
    pub fn create(
        final_path: &Path,
        schema: Schema,
        metadata: &[(String, String)],
        options: &ParquetOptions,
    ) -> Result<Self, ExportError> {
        let name = final_path
            .file_stem()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let schema = Arc::new(schema.with_metadata(metadata.iter().cloned().collect()));
        let cols = schema
            .fields()
            .iter()
            .map(|f| Column::for_field(f))
            .collect::<Result<Vec<_>, _>>()?;
        let level = ZstdLevel::try_new(options.zstd_level)
            .map_err(|e| ExportError::Parquet(name.clone(), e.to_string()))?;
        let props = dictionary_columns(&schema, WriterProperties::builder())
            .set_compression(Compression::ZSTD(level))
            .set_key_value_metadata(Some(
                metadata
                    .iter()
                    .map(|(k, v)| KeyValue::new(k.clone(), v.clone()))
                    .collect(),
            ))
            .set_created_by(format!("grapple {}", env!("CARGO_PKG_VERSION")))
            .build();
        let tmp = TempFile {
            path: temp_name(final_path),
            keep: false,
        };
        let file = File::create(&tmp.path).map_err(|e| ExportError::Io(tmp.path.clone(), e))?;
        let writer = ArrowWriter::try_new(file, schema.clone(), Some(props))
            .map_err(|e| ExportError::Parquet(name.clone(), e.to_string()))?;
        Ok(Self {
            name,
            final_path: final_path.to_path_buf(),
            tmp,
            schema,
            writer: Some(writer),
            cols,
            pending: 0,
            rows: 0,
            batch_rows: options.batch_rows.max(1),
            failed: false,
        })
    }

    /// Rows written so far (buffered or flushed).
    pub fn rows(&self) -> u64 {
        self.rows
    }

    /// Appends one row: `fill` calls one [`Row`] method per column in schema order.
    /// Every `batch_rows` rows are written out as one row group.
    pub fn push(&mut self, fill: impl FnOnce(&mut Row<'_>)) -> Result<(), ExportError> {
        if self.failed {
            return Err(ExportError::Schema(format!(
                "table {} failed earlier",
                self.name
            )));
        }
        let mut row = Row {
            cols: &mut self.cols,
            i: 0,
            bad: false,
        };
        fill(&mut row);
        if row.bad || row.i != self.schema.fields().len() {
            self.failed = true;
            return Err(ExportError::Schema(format!(
                "table {}: row does not match the schema",
                self.name
            )));
        }
        self.rows += 1;
        self.pending += 1;
        if self.pending >= self.batch_rows {
            self.flush()?;
        }
        Ok(())
    }

    /// Writes the buffered rows as one row group.
    pub fn flush(&mut self) -> Result<(), ExportError> {
        if self.pending == 0 {
            return Ok(());
        }
        let arrays: Vec<ArrayRef> = self.cols.iter_mut().map(Column::finish).collect();
        self.pending = 0;
        let err = |e: String| ExportError::Parquet(self.name.clone(), e);
        let batch =
            RecordBatch::try_new(self.schema.clone(), arrays).map_err(|e| err(e.to_string()))?;
        let w = self
            .writer
            .as_mut()
            .ok_or_else(|| err("writer closed".into()))?;
        w.write(&batch).map_err(|e| err(e.to_string()))?;
        w.flush().map_err(|e| err(e.to_string()))
    }

    /// Flushes, closes (footer), fsyncs and renames the file to its final name.
    pub fn finish(mut self) -> Result<TableSummary, ExportError> {
        self.flush()?;
        let name = self.name.clone();
        let w = self
            .writer
            .take()
            .ok_or_else(|| ExportError::Parquet(name.clone(), "writer closed".into()))?;
        let file = w
            .into_inner()
            .map_err(|e| ExportError::Parquet(name.clone(), e.to_string()))?;
        file.sync_all()
            .map_err(|e| ExportError::Io(self.tmp.path.clone(), e))?;
        drop(file);
        std::fs::rename(&self.tmp.path, &self.final_path)
            .map_err(|e| ExportError::Io(self.final_path.clone(), e))?;
        self.tmp.keep = true;
        if let Some(dir) = self.final_path.parent() {
            sync_dir(dir).map_err(|e| ExportError::Io(dir.to_path_buf(), e))?;
        }
        Ok(TableSummary {
            name,
            path: self.final_path.clone(),
            rows: self.rows,
        })
    }
}
