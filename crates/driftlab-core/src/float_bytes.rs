//! Long `f64` vectors in cached artefacts as one byte string of little-endian floats
//! (`#[serde(with = "crate::float_bytes")]`): exact to the bit, NaN payloads included, and
//! written and read at memory speed instead of one CBOR item per number. Formats without
//! byte strings (JSON) get an array of bytes; a plain array of numbers is accepted on input.

use serde::de::{self, SeqAccess, Visitor};
use serde::{Deserializer, Serializer};

/// Serialise `values` as their little-endian bytes.
pub fn serialize<S: Serializer>(values: &[f64], s: S) -> Result<S::Ok, S::Error> {
    let mut bytes = Vec::with_capacity(values.len() * 8);
    for v in values {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    s.serialize_bytes(&bytes)
}

/// Read what [`serialize`] wrote (or an array of numbers).
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
    d.deserialize_byte_buf(FloatsVisitor)
}

struct FloatsVisitor;

impl<'de> Visitor<'de> for FloatsVisitor {
    type Value = Vec<f64>;

    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("a byte string of little-endian f64 values")
    }

    fn visit_bytes<E: de::Error>(self, b: &[u8]) -> Result<Vec<f64>, E> {
        if !b.len().is_multiple_of(8) {
            return Err(E::invalid_length(b.len(), &self));
        }
        Ok(b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect())
    }

    fn visit_byte_buf<E: de::Error>(self, b: Vec<u8>) -> Result<Vec<f64>, E> {
        self.visit_bytes(&b)
    }

    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Vec<f64>, A::Error> {
        let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0));
        while let Some(v) = seq.next_element()? {
            out.push(v);
        }
        Ok(out)
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Serialize, Deserialize, PartialEq, Debug)]
    struct Holder {
        #[serde(with = "super")]
        v: Vec<f64>,
    }

    #[test]
    fn cbor_round_trip_is_exact_to_the_bit() {
        let nan_payload = f64::from_bits(0x7ff8_0000_dead_beef);
        let v = vec![
            0.1,
            -0.0,
            f64::INFINITY,
            f64::MIN_POSITIVE / 4.0,
            nan_payload,
            1e300,
        ];
        let mut bytes = Vec::new();
        ciborium::into_writer(&Holder { v: v.clone() }, &mut bytes).unwrap();
        // One byte string: 8 bytes per float plus a few bytes of framing.
        assert!(bytes.len() < 8 * v.len() + 16, "{} bytes", bytes.len());
        let back: Holder = ciborium::from_reader(bytes.as_slice()).unwrap();
        let bits = |x: &[f64]| x.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back.v), bits(&v));
    }

    #[test]
    fn a_plain_array_of_numbers_is_read_and_a_ragged_byte_string_refused() {
        let back: Holder = serde_json::from_str(r#"{"v": [1.5, -2.0]}"#).unwrap();
        assert_eq!(back.v, [1.5, -2.0]);
        let mut bytes = Vec::new();
        #[derive(Serialize)]
        struct Raw {
            #[serde(with = "serde_bytes_shim")]
            v: Vec<u8>,
        }
        mod serde_bytes_shim {
            pub fn serialize<S: serde::Serializer>(v: &[u8], s: S) -> Result<S::Ok, S::Error> {
                s.serialize_bytes(v)
            }
        }
        ciborium::into_writer(&Raw { v: vec![0; 7] }, &mut bytes).unwrap();
        assert!(ciborium::from_reader::<Holder, _>(bytes.as_slice()).is_err());
    }
}
