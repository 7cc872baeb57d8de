//! NumPy `.npy` arrays (format 1.0: magic, header dict, raw little-endian data), so that the
//! Python tools take a mesh as the renderer loaded it with `numpy.load` instead of parsing the
//! model file a second time.

/// An `.npy` file of a C-ordered array of `shape` with element type `descr` (`<f8`, `<u4`)
/// and the little-endian bytes `data`.
pub fn npy(descr: &str, shape: &[usize], data: Vec<u8>) -> Vec<u8> {
    let dims: Vec<String> = shape.iter().map(|d| d.to_string()).collect();
    let shape_text = if dims.len() == 1 { format!("({},)", dims[0]) } else { format!("({})", dims.join(", ")) };
    let mut header = format!("{{'descr': '{descr}', 'fortran_order': False, 'shape': {shape_text}, }}");
    // Magic (6) + version (2) + length (2) + header + '\n' is padded to a multiple of 64.
    let unpadded = 10 + header.len() + 1;
    header.push_str(&" ".repeat((64 - unpadded % 64) % 64));
    header.push('\n');
    let mut out = Vec::with_capacity(10 + header.len() + data.len());
    out.extend_from_slice(b"\x93NUMPY\x01\x00");
    out.extend_from_slice(&(header.len() as u16).to_le_bytes());
    out.extend_from_slice(header.as_bytes());
    out.extend(data);
    out
}

/// Rows of three f64 (`<f8`, shape (n, 3)).
pub fn f64_rows3(rows: impl ExactSizeIterator<Item = [f64; 3]>) -> Vec<u8> {
    let n = rows.len();
    npy("<f8", &[n, 3], rows.flat_map(|r| r.into_iter().flat_map(f64::to_le_bytes)).collect())
}

/// Rows of three u32 (`<u4`, shape (n, 3)).
pub fn u32_rows3(rows: impl ExactSizeIterator<Item = [u32; 3]>) -> Vec<u8> {
    let n = rows.len();
    npy("<u4", &[n, 3], rows.flat_map(|r| r.into_iter().flat_map(u32::to_le_bytes)).collect())
}

/// A float32 array (`<f4`) of `shape`.
pub fn f32_array(shape: &[usize], values: impl Iterator<Item = f32>) -> Vec<u8> {
    npy("<f4", shape, values.flat_map(f32::to_le_bytes).collect())
}

/// A uint16 array (`<u2`) of `shape`.
pub fn u16_array(shape: &[usize], values: &[u16]) -> Vec<u8> {
    npy("<u2", shape, values.iter().flat_map(|v| v.to_le_bytes()).collect())
}

/// A uint8 array (`|u1`) of `shape`.
pub fn u8_array(shape: &[usize], values: &[u8]) -> Vec<u8> {
    npy("|u1", shape, values.to_vec())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_is_padded_to_64_and_data_follows() {
        let bytes = f64_rows3([[1.0, 2.0, 3.0], [4.0, 5.0, 6.0]].into_iter());
        let len = u16::from_le_bytes([bytes[8], bytes[9]]) as usize;
        assert_eq!((10 + len) % 64, 0);
        let header = std::str::from_utf8(&bytes[10..10 + len]).unwrap();
        assert!(header.contains("'shape': (2, 3)") && header.ends_with('\n'));
        assert_eq!(bytes.len(), 10 + len + 48);
        assert_eq!(f64::from_le_bytes(bytes[10 + len + 40..].try_into().unwrap()), 6.0);
    }
}
