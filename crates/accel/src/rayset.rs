//! The ray-set files of `shared/formats/rays.md`: `PTTRIS01` (triangles), `PTRAYS01` (rays)
//! and `PTHITS01` (query results), read and written by the CLI's `rays` and `bench` commands and
//! by the `rayset` example. Little-endian, a 16-byte header (8-byte magic, `u64` record count)
//! and fixed-size records; a file whose length is not `16 + N × record size` is refused.
use pathtracer_math::{Ray, Vec3};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Why a ray-set file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum RaySetError {
    /// The file could not be opened or read.
    #[error("{}: cannot read", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file could not be created or written.
    #[error("{}: cannot write", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The cause.
        #[source]
        source: std::io::Error,
    },
    /// The file does not start with the expected magic.
    #[error("{}: not a {magic} file (bad magic)", path.display())]
    Magic {
        /// The file.
        path: PathBuf,
        /// The magic expected.
        magic: &'static str,
    },
    /// The length does not match the header's record count.
    #[error(
        "{}: the header says {records} records of {size} bytes, but the file holds {bytes} bytes after the header",
        path.display()
    )]
    Length {
        /// The file.
        path: PathBuf,
        /// Records according to the header.
        records: u64,
        /// Bytes per record.
        size: usize,
        /// Bytes after the header.
        bytes: usize,
    },
}

type Result<T> = std::result::Result<T, RaySetError>;

/// Triangle records: 9 × f32.
pub const TRIS_MAGIC: &[u8; 8] = b"PTTRIS01";
/// Ray records: org, tnear, dir, tfar (8 × f32).
pub const RAYS_MAGIC: &[u8; 8] = b"PTRAYS01";
/// Hit records: t (f32), prim (u32).
pub const HITS_MAGIC: &[u8; 8] = b"PTHITS01";

/// The `prim` of a miss.
pub const NO_HIT: u32 = u32::MAX;

/// One query result.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HitRecord {
    /// Distance of the closest intersection; `+inf` for a miss.
    pub t: f32,
    /// Primitive index; [`NO_HIT`] for a miss.
    pub prim: u32,
}

/// The bytes of the file `path`, checked against `magic` and the record `size`: the records
/// start at byte 16.
fn read_records(path: &Path, magic: &'static [u8; 8], size: usize) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).map_err(|source| RaySetError::Read { path: path.into(), source })?;
    if bytes.len() < 16 || &bytes[..8] != magic {
        let magic = std::str::from_utf8(magic).expect("ASCII magic");
        return Err(RaySetError::Magic { path: path.into(), magic });
    }
    let n = u64::from_le_bytes(bytes[8..16].try_into().expect("8 bytes"));
    let body = bytes.len() - 16;
    if !(body as u64).is_multiple_of(size as u64) || body as u64 / size as u64 != n {
        return Err(RaySetError::Length { path: path.into(), records: n, size, bytes: body });
    }
    Ok(bytes)
}

fn f32s<const N: usize>(rec: &[u8]) -> [f32; N] {
    std::array::from_fn(|i| f32::from_le_bytes(rec[4 * i..4 * i + 4].try_into().expect("4 bytes")))
}

/// Reads a `PTTRIS01` file.
pub fn read_tris(path: &Path) -> Result<Vec<[Vec3; 3]>> {
    let body = read_records(path, TRIS_MAGIC, 36)?;
    Ok(body[16..]
        .chunks_exact(36)
        .map(|r| {
            let v = f32s::<9>(r);
            [Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5]), Vec3::new(v[6], v[7], v[8])]
        })
        .collect())
}

/// Reads a `PTRAYS01` file.
pub fn read_rays(path: &Path) -> Result<Vec<Ray>> {
    let body = read_records(path, RAYS_MAGIC, 32)?;
    Ok(body[16..]
        .chunks_exact(32)
        .map(|r| {
            let v = f32s::<8>(r);
            Ray::with_interval(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[4], v[5], v[6]), v[3], v[7])
        })
        .collect())
}

/// Reads a `PTHITS01` file.
pub fn read_hits(path: &Path) -> Result<Vec<HitRecord>> {
    let body = read_records(path, HITS_MAGIC, 8)?;
    Ok(body[16..]
        .chunks_exact(8)
        .map(|r| HitRecord {
            t: f32::from_le_bytes(r[..4].try_into().expect("4")),
            prim: u32::from_le_bytes(r[4..].try_into().expect("4")),
        })
        .collect())
}

fn write_file(path: &Path, magic: &[u8; 8], n: usize, body: &[u8]) -> Result<()> {
    let write = || -> std::io::Result<()> {
        let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
        f.write_all(magic)?;
        f.write_all(&(n as u64).to_le_bytes())?;
        f.write_all(body)?;
        f.flush()
    };
    write().map_err(|source| RaySetError::Write { path: path.into(), source })
}

/// Writes a `PTTRIS01` file.
pub fn write_tris(path: &Path, tris: &[[Vec3; 3]]) -> Result<()> {
    let body: Vec<u8> =
        tris.iter().flat_map(|t| t.iter().flat_map(|v| v.to_array())).flat_map(f32::to_le_bytes).collect();
    write_file(path, TRIS_MAGIC, tris.len(), &body)
}

/// Writes a `PTRAYS01` file.
pub fn write_rays(path: &Path, rays: &[Ray]) -> Result<()> {
    let body: Vec<u8> = rays
        .iter()
        .flat_map(|r| [r.o.x, r.o.y, r.o.z, r.t_min, r.d.x, r.d.y, r.d.z, r.t_max])
        .flat_map(f32::to_le_bytes)
        .collect();
    write_file(path, RAYS_MAGIC, rays.len(), &body)
}

/// Writes a `PTHITS01` file.
pub fn write_hits(path: &Path, hits: &[HitRecord]) -> Result<()> {
    let body: Vec<u8> = hits.iter().flat_map(|h| h.t.to_le_bytes().into_iter().chain(h.prim.to_le_bytes())).collect();
    write_file(path, HITS_MAGIC, hits.len(), &body)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn files_round_trip_and_bad_lengths_are_refused() {
        let dir = std::env::temp_dir().join(format!("pt-rayset-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let tris = vec![[Vec3::ZERO, Vec3::X, Vec3::Y], [Vec3::ONE, Vec3::Z, Vec3::NEG_X]];
        write_tris(&dir.join("a.tris"), &tris).unwrap();
        assert_eq!(read_tris(&dir.join("a.tris")).unwrap(), tris);
        let rays = vec![Ray::with_interval(Vec3::ONE, Vec3::NEG_Z, 0.0, f32::INFINITY)];
        write_rays(&dir.join("a.rays"), &rays).unwrap();
        assert_eq!(read_rays(&dir.join("a.rays")).unwrap(), rays);
        let hits = vec![HitRecord { t: 1.5, prim: 3 }, HitRecord { t: f32::INFINITY, prim: NO_HIT }];
        write_hits(&dir.join("a.hits"), &hits).unwrap();
        assert_eq!(read_hits(&dir.join("a.hits")).unwrap(), hits);
        // Truncated file, wrong magic.
        let mut b = std::fs::read(dir.join("a.tris")).unwrap();
        b.pop();
        std::fs::write(dir.join("b.tris"), &b).unwrap();
        let e = read_tris(&dir.join("b.tris")).unwrap_err().to_string();
        assert!(e.contains("header says 2 records"), "{e}");
        let e = read_rays(&dir.join("a.tris")).unwrap_err().to_string();
        assert!(e.contains("not a PTRAYS01 file"), "{e}");
        let e = read_hits(&dir.join("missing.hits")).unwrap_err();
        assert!(matches!(e, RaySetError::Read { .. }) && e.to_string().ends_with("missing.hits: cannot read"), "{e}");
    }
}
