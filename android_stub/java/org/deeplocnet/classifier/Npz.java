package org.deeplocnet.classifier;

import java.io.ByteArrayOutputStream;
import java.io.File;
import java.io.IOException;
import java.io.InputStream;
import java.nio.ByteBuffer;
import java.nio.ByteOrder;
import java.nio.charset.StandardCharsets;
import java.util.Enumeration;
import java.util.LinkedHashMap;
import java.util.Map;
import java.util.zip.ZipEntry;
import java.util.zip.ZipFile;
import java.util.zip.ZipInputStream;

/**
 * Reads a numpy {@code .npz} archive (what {@code np.savez} writes) without dependencies.
 *
 * <p>An {@code .npz} is a zip of {@code .npy} files, STORED or DEFLATED; both are handled by
 * {@code java.util.zip}. Each {@code .npy} is a magic string, a version (1.x: 2-byte header
 * length, 2.x/3.x: 4-byte), a Python-literal header ({@code descr}, {@code fortran_order},
 * {@code shape}) and the raw data. Supported dtypes: little-endian {@code <f2 <f4 <f8 <u2}
 * (floats returned as doubles; {@code <u2} as its 16-bit values, {@link Array#u2}) and
 * {@code <U} unicode (UTF-32LE, returned as a string). C order only.
 *
 * <pre>
 *   Map&lt;String, Npz.Array&gt; arrays = Npz.read(new File("model.npz"));
 *   double[] w0 = arrays.get("W0").data;   // row-major, shape arrays.get("W0").shape
 * </pre>
 */
public final class Npz {
    private static final byte[] MAGIC = {(byte) 0x93, 'N', 'U', 'M', 'P', 'Y'};

    private Npz() {}

    /** One array: a numeric payload ({@link #data}) or a unicode string ({@link #text}). */
    public static final class Array {
        public final int[] shape;
        /** Floating-point payloads as doubles; null for {@code <u2} (see {@link #u2}) and text. */
        public final double[] data;
        /** A {@code <u2} payload as stored, 2 bytes per element (a big table stays small). */
        public final char[] u2;
        public final String text;
        /** The numpy dtype as stored, e.g. {@code "<f4"}, {@code "<u2"}, {@code "<U12"}. */
        public final String dtype;

        Array(int[] shape, double[] data, String text, String dtype) {
            this(shape, data, null, text, dtype);
        }

        Array(int[] shape, double[] data, char[] u2, String text, String dtype) {
            this.shape = shape;
            this.data = data;
            this.u2 = u2;
            this.text = text;
            this.dtype = dtype;
        }

        /** True for a floating-point payload ({@code <f2 <f4 <f8}). */
        public boolean isFloat() {
            return dtype.startsWith("<f");
        }

        /** Number of elements (1 for a 0-d array). */
        public int size() {
            int n = 1;
            for (int s : shape) {
                n *= s;
            }
            return n;
        }
    }

    /** Reads every entry of the archive at {@code file} (random access through the zip directory). */
    public static Map<String, Array> read(File file) throws IOException {
        Map<String, Array> out = new LinkedHashMap<>();
        try (ZipFile zip = new ZipFile(file)) {
            Enumeration<? extends ZipEntry> entries = zip.entries();
            while (entries.hasMoreElements()) {
                ZipEntry e = entries.nextElement();
                try (InputStream in = zip.getInputStream(e)) {
                    out.put(stripSuffix(e.getName()), parseNpy(readAll(in), e.getName()));
                }
            }
        }
        return out;
    }

    /** Reads an archive from a stream, e.g. an Android asset ({@code getAssets().open(...)}). */
    public static Map<String, Array> read(InputStream stream) throws IOException {
        Map<String, Array> out = new LinkedHashMap<>();
        ZipInputStream zin = new ZipInputStream(stream);
        for (ZipEntry e = zin.getNextEntry(); e != null; e = zin.getNextEntry()) {
            out.put(stripSuffix(e.getName()), parseNpy(readAll(zin), e.getName()));
        }
        return out;
    }

    private static String stripSuffix(String name) {
        return name.endsWith(".npy") ? name.substring(0, name.length() - 4) : name;
    }

    private static byte[] readAll(InputStream in) throws IOException {
        ByteArrayOutputStream buf = new ByteArrayOutputStream();
        byte[] chunk = new byte[1 << 16];
        for (int n = in.read(chunk); n > 0; n = in.read(chunk)) {
            buf.write(chunk, 0, n);
        }
        return buf.toByteArray();
    }

    /** Parses one {@code .npy} payload; {@code name} is only used in error messages. */
    static Array parseNpy(byte[] b, String name) throws IOException {
        for (int i = 0; i < MAGIC.length; i++) {
            if (b.length < 10 || b[i] != MAGIC[i]) {
                throw new IOException(name + ": not a .npy entry (bad magic)");
            }
        }
        int major = b[6] & 0xff;
        ByteBuffer bb = ByteBuffer.wrap(b).order(ByteOrder.LITTLE_ENDIAN);
        int headerLen;
        int start;
        if (major == 1) {
            headerLen = bb.getShort(8) & 0xffff;
            start = 10;
        } else if (major == 2 || major == 3) {
            headerLen = bb.getInt(8);
            start = 12;
        } else {
            throw new IOException(name + ": unsupported .npy version " + major);
        }
        if (headerLen < 0 || start + headerLen > b.length) {
            throw new IOException(name + ": truncated .npy header");
        }
        // versions 1 and 2 encode the header in latin-1, version 3 in UTF-8
        String header = new String(b, start, headerLen,
                major == 3 ? StandardCharsets.UTF_8 : StandardCharsets.ISO_8859_1);
        String descr = headerValue(header, "descr", name);
        String fortran = headerValue(header, "fortran_order", name);
        String shapeText = headerValue(header, "shape", name);
        if (!fortran.startsWith("False")) {
            throw new IOException(name + ": Fortran-ordered arrays are not supported");
        }
        int[] shape = parseShape(shapeText, name);
        int count = 1;
        for (int s : shape) {
            count *= s;
        }
        int offset = start + headerLen;
        String dt = unquote(descr);
        if (dt.startsWith("<U")) {
            int chars = Integer.parseInt(dt.substring(2));
            return new Array(shape, null, readUtf32(b, offset, chars * count, name), dt);
        }
        int width;
        switch (dt) {
            case "<f2": case "<u2": width = 2; break;
            case "<f4": width = 4; break;
            case "<f8": width = 8; break;
            default: throw new IOException(name + ": unsupported dtype " + dt);
        }
        if (offset + (long) width * count > b.length) {
            throw new IOException(name + ": truncated .npy data");
        }
        if (dt.equals("<u2")) {
            char[] u2 = new char[count];
            for (int i = 0; i < count; i++) {
                u2[i] = bb.getChar(offset + 2 * i);
            }
            return new Array(shape, null, u2, null, dt);
        }
        double[] data = new double[count];
        for (int i = 0; i < count; i++) {
            int p = offset + i * width;
            if (width == 2) {
                data[i] = halfToFloat(bb.getShort(p));
            } else if (width == 4) {
                data[i] = bb.getFloat(p);
            } else {
                data[i] = bb.getDouble(p);
            }
        }
        return new Array(shape, data, null, dt);
    }

    /** The raw text after {@code 'key':} in the header dict, up to the next top-level comma. */
    private static String headerValue(String header, String key, String name) throws IOException {
        int k = header.indexOf("'" + key + "'");
        if (k < 0) {
            throw new IOException(name + ": .npy header has no " + key);
        }
        int colon = header.indexOf(':', k);
        int depth = 0;
        int i = colon + 1;
        StringBuilder sb = new StringBuilder();
        for (; i < header.length(); i++) {
            char c = header.charAt(i);
            if (c == '(') depth++;
            if (c == ')') depth--;
            if ((c == ',' && depth == 0) || c == '}') break;
            sb.append(c);
        }
        return sb.toString().trim();
    }

    private static String unquote(String s) {
        s = s.trim();
        if (s.length() >= 2 && (s.charAt(0) == '\'' || s.charAt(0) == '"')) {
            return s.substring(1, s.length() - 1);
        }
        return s;
    }

    private static int[] parseShape(String text, String name) throws IOException {
        String inner = text.trim();
        if (!inner.startsWith("(") || !inner.endsWith(")")) {
            throw new IOException(name + ": bad shape " + text);
        }
        inner = inner.substring(1, inner.length() - 1).trim();
        if (inner.isEmpty()) {
            return new int[0];
        }
        String[] parts = inner.split(",");
        int n = 0;
        int[] dims = new int[parts.length];
        for (String p : parts) {
            if (!p.trim().isEmpty()) {
                dims[n++] = Integer.parseInt(p.trim());
            }
        }
        int[] shape = new int[n];
        System.arraycopy(dims, 0, shape, 0, n);
        return shape;
    }

    private static String readUtf32(byte[] b, int offset, int chars, String name) throws IOException {
        if (offset + 4L * chars > b.length) {
            throw new IOException(name + ": truncated unicode data");
        }
        StringBuilder sb = new StringBuilder(chars);
        ByteBuffer bb = ByteBuffer.wrap(b).order(ByteOrder.LITTLE_ENDIAN);
        for (int i = 0; i < chars; i++) {
            int cp = bb.getInt(offset + 4 * i);
            if (cp == 0) {
                break; // numpy pads short strings with NULs
            }
            sb.appendCodePoint(cp);
        }
        return sb.toString();
    }

    /** IEEE 754 binary16 to float (Float.float16ToFloat only exists from Java 20). */
    static float halfToFloat(short h) {
        int bits = h & 0xffff;
        int sign = (bits & 0x8000) << 16;
        int exp = (bits >>> 10) & 0x1f;
        int mant = bits & 0x3ff;
        if (exp == 0x1f) {
            return Float.intBitsToFloat(sign | 0x7f800000 | (mant << 13));
        }
        if (exp == 0) {
            if (mant == 0) {
                return Float.intBitsToFloat(sign);
            }
            float v = mant / 1024f / 16384f; // subnormal: mant * 2^-24
            return sign != 0 ? -v : v;
        }
        return Float.intBitsToFloat(sign | ((exp + 112) << 23) | (mant << 13));
    }
}
