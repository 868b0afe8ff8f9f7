//! KTX 2.0 files with full mip chains, for engines (issue "hand-painted mip levels": plain
//! glTF cannot carry custom mip levels, a KTX2 texture can).
//!
//! Uncompressed RGBA8: `VK_FORMAT_R8G8B8A8_SRGB` for colour atlases, `..._UNORM` for data
//! (masks, normal and shininess maps). The layout follows the Khronos KTX 2.0
//! specification: header, level index (level 0 first), a basic data format descriptor,
//! one key/value pair (KTXwriter), then the level data from the smallest level to the
//! largest, each level 4-byte aligned. No supercompression.
//!
//! [`encode_uastc`] writes Basis Universal UASTC textures instead (`KHR_texture_basisu`,
//! `--ktx2`), from the blocks [`crate::export::basisu`] encodes.
//!
//! Pure: returns bytes.

use glam::Vec4;

use crate::imaging::{Rgba, Srgb8Encoder};

const IDENTIFIER: [u8; 12] = [
    0xAB, b'K', b'T', b'X', b' ', b'2', b'0', 0xBB, b'\r', b'\n', 0x1A, b'\n',
];
/// `VK_FORMAT_R8G8B8A8_UNORM`.
pub const VK_FORMAT_R8G8B8A8_UNORM: u32 = 37;
/// `VK_FORMAT_R8G8B8A8_SRGB`.
pub const VK_FORMAT_R8G8B8A8_SRGB: u32 = 43;

/// How the texels are stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Encoding {
    /// Linear colour encoded with the sRGB curve (alpha stays linear).
    Srgb,
    /// Linear data in [0, 1], stored as is.
    Unorm,
}

impl Encoding {
    pub fn vk_format(self) -> u32 {
        match self {
            Encoding::Srgb => VK_FORMAT_R8G8B8A8_SRGB,
            Encoding::Unorm => VK_FORMAT_R8G8B8A8_UNORM,
        }
    }
}

/// The RGBA8 bytes of one level as the file stores them.
pub fn level_bytes(texels: &[impl Rgba], encoding: Encoding) -> Vec<u8> {
    let unorm = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    let srgb = Srgb8Encoder::new();
    texels
        .iter()
        .map(|t| t.rgba())
        .flat_map(|t| match encoding {
            Encoding::Srgb => [
                srgb.encode(t.x),
                srgb.encode(t.y),
                srgb.encode(t.z),
                unorm(t.w),
            ],
            Encoding::Unorm => [unorm(t.x), unorm(t.y), unorm(t.z), unorm(t.w)],
        })
        .collect()
}

/// A KTX2 file of a square texture whose levels (level 0 first, each half the size of the
/// one before, down to 1×1) are given as linear texels.
pub fn encode(levels: &[(u32, Vec<Vec4>)], encoding: Encoding) -> Vec<u8> {
    assert!(!levels.is_empty(), "a texture has a level 0");
    let kvd = key_value(
        b"KTXwriter",
        concat!("paintbake ", env!("CARGO_PKG_VERSION")).as_bytes(),
    );
    let stored: Vec<(Vec<u8>, usize)> = levels
        .iter()
        .map(|(_, texels)| {
            let bytes = level_bytes(texels, encoding);
            let len = bytes.len();
            (bytes, len)
        })
        .collect();
    // Uncompressed RGBA8 levels are aligned to the texel size, 4.
    container(
        Header {
            vk_format: encoding.vk_format(),
            size: levels[0].0,
            scheme: 0,
        },
        &data_format_descriptor(encoding),
        &kvd,
        (4, 4),
        &stored,
    )
}

/// The fields of a KTX2 header that differ between paintbake's two writers.
struct Header {
    vk_format: u32,
    /// Level 0's width and height.
    size: u32,
    /// `supercompressionScheme`.
    scheme: u32,
}

/// A whole KTX2 file of a square 2D texture: the header, the level index, the data format
/// descriptor `dfd`, the key/value data `kvd` and each level's stored bytes (level 0
/// first in `levels`, with its uncompressed length), written smallest level first as the
/// specification orders them. The level data starts at a multiple of `align.0` and each
/// level at a multiple of `align.1`.
fn container(
    header: Header,
    dfd: &[u8],
    kvd: &[u8],
    align: (usize, usize),
    levels: &[(Vec<u8>, usize)],
) -> Vec<u8> {
    // Identifier, nine u32 fields, four u32 and two u64 index fields.
    let header_len = 12 + 9 * 4 + 4 * 4 + 2 * 8;
    let index_len = 24 * levels.len();
    let dfd_offset = header_len + index_len;
    let kvd_offset = dfd_offset + dfd.len();
    let mut offsets = vec![0usize; levels.len()];
    let mut cursor = (kvd_offset + kvd.len()).next_multiple_of(align.0);
    for i in (0..levels.len()).rev() {
        cursor = cursor.next_multiple_of(align.1);
        offsets[i] = cursor;
        cursor += levels[i].0.len();
    }
    let mut out = Vec::with_capacity(cursor);
    out.extend_from_slice(&IDENTIFIER);
    for word in [
        header.vk_format,
        1, // typeSize: bytes per component (1 for block formats too)
        header.size,
        header.size,
        0, // pixelDepth: 2D
        0, // layerCount: not an array
        1, // faceCount
        levels.len() as u32,
        header.scheme,
    ] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    for word in [
        dfd_offset as u32,
        dfd.len() as u32,
        kvd_offset as u32,
        kvd.len() as u32,
    ] {
        out.extend_from_slice(&word.to_le_bytes());
    }
    out.extend_from_slice(&0u64.to_le_bytes()); // sgdByteOffset: no global data
    out.extend_from_slice(&0u64.to_le_bytes()); // sgdByteLength
    for (offset, (stored, raw)) in offsets.iter().zip(levels) {
        for word in [*offset as u64, stored.len() as u64, *raw as u64] {
            out.extend_from_slice(&word.to_le_bytes());
        }
    }
    debug_assert_eq!(out.len(), dfd_offset);
    out.extend_from_slice(dfd);
    out.extend_from_slice(kvd);
    for i in (0..levels.len()).rev() {
        out.resize(offsets[i], 0);
        out.extend_from_slice(&levels[i].0);
    }
    out
}

/// The basic data format descriptor of RGBA8 (Khronos Data Format 1.3, model RGBSDA,
/// BT.709 primaries, sRGB or linear transfer, four 8-bit samples).
fn data_format_descriptor(encoding: Encoding) -> Vec<u8> {
    let samples = 4u32;
    let block_size = 24 + 16 * samples;
    let mut d = Vec::new();
    d.extend_from_slice(&(4 + block_size).to_le_bytes()); // dfdTotalSize
    d.extend_from_slice(&0u32.to_le_bytes()); // vendorId 0 (Khronos), descriptorType 0 (basic)
    d.extend_from_slice(&(2u32 | (block_size << 16)).to_le_bytes()); // version 2, block size
    let transfer = match encoding {
        Encoding::Srgb => 2u8, // KHR_DF_TRANSFER_SRGB
        Encoding::Unorm => 1,  // KHR_DF_TRANSFER_LINEAR
    };
    d.extend_from_slice(&[1, 1, transfer, 0]); // model RGBSDA, primaries BT709, flags: straight alpha
    d.extend_from_slice(&[0, 0, 0, 0]); // texel block 1×1×1×1 (stored minus one)
    d.extend_from_slice(&[4, 0, 0, 0, 0, 0, 0, 0]); // bytesPlane0 = 4
    for (i, channel) in [0u8, 1, 2, 15].into_iter().enumerate() {
        // Alpha is linear even in an sRGB texture.
        let qualifiers = if channel == 15 && encoding == Encoding::Srgb {
            0x10 // KHR_DF_SAMPLE_DATATYPE_LINEAR
        } else {
            0
        };
        d.extend_from_slice(&((i as u16) * 8).to_le_bytes()); // bitOffset
        d.push(7); // bitLength - 1
        d.push(channel | qualifiers);
        d.extend_from_slice(&[0, 0, 0, 0]); // samplePosition
        d.extend_from_slice(&0u32.to_le_bytes()); // sampleLower
        d.extend_from_slice(&255u32.to_le_bytes()); // sampleUpper
    }
    d
}

/// One key/value entry (NUL-terminated key and value), padded to 4 bytes.
fn key_value(key: &[u8], value: &[u8]) -> Vec<u8> {
    let length = (key.len() + 1 + value.len() + 1) as u32;
    let mut kv = length.to_le_bytes().to_vec();
    kv.extend_from_slice(key);
    kv.push(0);
    kv.extend_from_slice(value);
    kv.push(0);
    kv.resize(kv.len().next_multiple_of(4), 0);
    kv
}

/// `KHR_DF_MODEL_UASTC`, the colour model of Basis Universal's UASTC blocks.
const KHR_DF_MODEL_UASTC: u8 = 166;
/// KTX2 `supercompressionScheme` 2: each level Zstandard-compressed on its own.
pub const SUPERCOMPRESSION_ZSTD: u32 = 2;
/// The Zstandard level of the UASTC levels: near zstd's best ratio (19 buys ~1% more for
/// twice the time on 1024² atlases), still well under the encoder's own time.
const ZSTD_LEVEL: i32 = 18;

/// A KTX2 file of a square UASTC texture as `KHR_texture_basisu` wants it: `vkFormat`
/// undefined, the UASTC data format descriptor (sRGB or linear transfer, RGB or RGBA
/// channel), every level Zstandard-supercompressed, level 0 first in `levels` and the
/// smallest first in the file.
pub fn encode_uastc(levels: &[(u32, Vec<u8>)], srgb: bool, alpha: bool) -> Vec<u8> {
    assert!(!levels.is_empty(), "a texture has a level 0");
    let stored: Vec<(Vec<u8>, usize)> = levels
        .iter()
        .map(|(_, blocks)| {
            let packed =
                zstd::bulk::compress(blocks, ZSTD_LEVEL).expect("zstd compresses into memory");
            (packed, blocks.len())
        })
        .collect();
    let kvd = key_value(
        b"KTXwriter",
        concat!(
            "paintbake ",
            env!("CARGO_PKG_VERSION"),
            " / basisu 1.16 UASTC"
        )
        .as_bytes(),
    );
    // Supercompressed levels need no alignment (the specification's lcm is 1); they start
    // after the key/value data, aligned to 8 for readers that map them.
    container(
        Header {
            // VK_FORMAT_UNDEFINED, as Basis Universal requires.
            vk_format: 0,
            size: levels[0].0,
            scheme: SUPERCOMPRESSION_ZSTD,
        },
        &uastc_descriptor(srgb, alpha),
        &kvd,
        (8, 1),
        &stored,
    )
}

/// The UASTC data format descriptor: one 128-bit sample over a 4×4 block
/// (KTX 2.0 specification, "Basis Universal UASTC"; the layout basisu's own writer uses).
fn uastc_descriptor(srgb: bool, alpha: bool) -> Vec<u8> {
    let block_size = 24u32 + 16;
    let mut d = Vec::new();
    d.extend_from_slice(&(4 + block_size).to_le_bytes()); // dfdTotalSize
    d.extend_from_slice(&0u32.to_le_bytes()); // vendorId 0 (Khronos), descriptorType 0
    d.extend_from_slice(&(2u32 | (block_size << 16)).to_le_bytes()); // version 2
    let transfer = if srgb { 2u8 } else { 1 };
    d.extend_from_slice(&[KHR_DF_MODEL_UASTC, 1, transfer, 0]); // BT.709, straight alpha
    d.extend_from_slice(&[3, 3, 0, 0]); // texel block 4×4×1×1 (stored minus one)
    d.extend_from_slice(&[16, 0, 0, 0, 0, 0, 0, 0]); // bytesPlane0 = 16
    // KHR_DF_CHANNEL_UASTC_RGB = 0, KHR_DF_CHANNEL_UASTC_RGBA = 3.
    let channel = if alpha { 3u8 } else { 0 };
    d.extend_from_slice(&0u16.to_le_bytes()); // bitOffset
    d.push(127); // bitLength - 1
    d.push(channel);
    d.extend_from_slice(&[0, 0, 0, 0]); // samplePosition
    d.extend_from_slice(&0u32.to_le_bytes()); // sampleLower
    d.extend_from_slice(&u32::MAX.to_le_bytes()); // sampleUpper
    d
}

/// One level of a UASTC KTX2 file as [`read_uastc`] returns it.
#[derive(Clone, Debug)]
pub struct UastcLevel {
    pub size: u32,
    /// The level's UASTC blocks, after Zstandard decompression.
    pub blocks: Vec<u8>,
}

/// The levels of a UASTC KTX2 file that [`encode_uastc`] wrote (level 0 first), for
/// read-back checks. Refuses other formats.
pub fn read_uastc(bytes: &[u8]) -> Result<(Vec<UastcLevel>, bool), String> {
    let word = |at: usize| -> Result<u32, String> {
        bytes
            .get(at..at + 4)
            .map(|b| u32::from_le_bytes(b.try_into().expect("four bytes")))
            .ok_or_else(|| "the file is cut short".to_string())
    };
    let long = |at: usize| -> Result<usize, String> {
        bytes
            .get(at..at + 8)
            .map(|b| u64::from_le_bytes(b.try_into().expect("eight bytes")) as usize)
            .ok_or_else(|| "the file is cut short".to_string())
    };
    if bytes.get(..12) != Some(&IDENTIFIER[..]) {
        return Err("not a KTX2 file".into());
    }
    if word(12)? != 0 {
        return Err("vkFormat is not VK_FORMAT_UNDEFINED (not Basis Universal)".into());
    }
    let size = word(20)?;
    let count = word(40)?.max(1) as usize;
    let scheme = word(44)?;
    let dfd = word(48)? as usize;
    if bytes.get(dfd + 12) != Some(&KHR_DF_MODEL_UASTC) {
        return Err("the data format descriptor is not UASTC".into());
    }
    let alpha = bytes.get(dfd + 31) == Some(&3);
    let mut levels = Vec::with_capacity(count);
    for l in 0..count {
        let at = 80 + 24 * l;
        let (offset, length, raw) = (long(at)?, long(at + 8)?, long(at + 16)?);
        let data = bytes
            .get(offset..offset + length)
            .ok_or_else(|| format!("level {l} lies outside the file"))?;
        let blocks = match scheme {
            0 => data.to_vec(),
            SUPERCOMPRESSION_ZSTD => {
                zstd::bulk::decompress(data, raw).map_err(|e| format!("level {l}: zstd: {e}"))?
            }
            other => return Err(format!("supercompression scheme {other} is not read here")),
        };
        levels.push(UastcLevel {
            size: (size >> l).max(1),
            blocks,
        });
    }
    Ok((levels, alpha))
}

#[cfg(test)]
mod tests;
