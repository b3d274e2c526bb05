package org.deeplocnet.classifier;

import java.io.BufferedReader;
import java.io.File;
import java.io.IOException;
import java.io.InputStream;
import java.io.InputStreamReader;
import java.io.PrintStream;
import java.nio.charset.StandardCharsets;
import java.util.List;
import java.util.Locale;
import java.util.Map;

/**
 * p_LOS from {@code model.npz} (the MLP) or {@code lut.npz} (the table), with no dependencies:
 * the same numbers as {@code deeplocnet.runtime.Classifier}, for apps that want the
 * classifier without Python. Schemas: docs/FORMATS.md.
 *
 * <pre>
 *   LosClassifier clf = LosClassifier.load(new File(dir, "lut.npz"));
 *   double p = clf.pLos(deMetres, drMetres);         // probability of line of sight
 * </pre>
 *
 * Inputs are raw metres. The MLP applies the file's input transform ({@code none} or
 * {@code log1p}, negatives clamped to 0 first), offset and scale, then Dense+ReLU layers and a
 * two-class softmax. The LUT interpolates bilinearly in the transformed axis coordinate and
 * clamps outside the grid. Arithmetic is in double; the Python runtime uses float32, so the two
 * agree to about 1e-6. Instances are immutable and thread-safe.
 *
 * <p>Command line (used by the parity test): {@code java org.deeplocnet.classifier.LosClassifier
 * FILE.npz < pairs} reads "de dr" lines and prints one p_LOS per line.
 */
public abstract class LosClassifier {

    /** p_LOS for one (de, dr) pair in metres. */
    public abstract double pLos(double de, double dr);

    /** p_LOS for many pairs, written into {@code out}. */
    public void pLos(double[] de, double[] dr, double[] out) {
        for (int k = 0; k < de.length; k++) {
            out[k] = pLos(de[k], dr[k]);
        }
    }

    /** Opens a model or LUT file; the kind is taken from {@code meta}'s {@code kind}. */
    public static LosClassifier load(File file) throws IOException {
        return fromArrays(Npz.read(file), file.getName());
    }

    /** Opens a model or LUT from a stream (an Android asset, say). */
    public static LosClassifier load(InputStream stream, String name) throws IOException {
        return fromArrays(Npz.read(stream), name);
    }

    static LosClassifier fromArrays(Map<String, Npz.Array> arrays, String name) throws IOException {
        Npz.Array metaArr = arrays.get("meta");
        if (metaArr == null || metaArr.text == null) {
            throw new IOException(name + ": no unicode 'meta' entry, not a deeplocnet model file");
        }
        Map<String, Object> meta;
        try {
            meta = MiniJson.object(metaArr.text);
        } catch (RuntimeException e) {
            throw new IOException(name + ": meta is not valid JSON (" + e.getMessage() + ")");
        }
        Object schema = meta.get("schema");
        if (!(schema instanceof Double) || (Double) schema != 1.0) {
            throw new IOException(name + ": meta schema == " + schema + ", this reader reads 1");
        }
        Object kind = meta.get("kind");
        if (kind == null) {
            kind = arrays.containsKey("W0") ? "mlp" : "lut";
        }
        if ("mlp".equals(kind)) {
            return new Mlp(arrays, meta, name);
        }
        if ("lut".equals(kind)) {
            return new Lut(arrays, meta, name);
        }
        throw new IOException(name + ": meta kind == " + kind + ", must be mlp or lut");
    }

    static boolean log1pTransform(Object t, String name) throws IOException {
        if (t == null || "none".equals(t)) {
            return false;
        }
        if ("log1p".equals(t)) {
            return true;
        }
        throw new IOException(name + ": transform " + t + " is not none or log1p");
    }

    static double[] pair(Object v, double dflt, String key, String name) throws IOException {
        if (v == null) {
            return new double[] {dflt, dflt};
        }
        if (v instanceof List && ((List<?>) v).size() == 2) {
            List<?> l = (List<?>) v;
            return new double[] {((Number) l.get(0)).doubleValue(), ((Number) l.get(1)).doubleValue()};
        }
        throw new IOException(name + ": meta " + key + " must be a list of two numbers");
    }

    /** Dense ReLU network with a softmax head. */
    static final class Mlp extends LosClassifier {
        private final double[][] w; // layer l: row-major (in, out)
        private final double[][] b;
        private final int[] fanIn;
        private final int[] fanOut;
        private final boolean log1p;
        private final double[] offset;
        private final double[] scale;
        private final int width;

        Mlp(Map<String, Npz.Array> arrays, Map<String, Object> meta, String name) throws IOException {
            int layers = 0;
            while (arrays.containsKey("W" + layers)) {
                layers++;
            }
            if (layers == 0) {
                throw new IOException(name + ": no weight arrays W0..");
            }
            w = new double[layers][];
            b = new double[layers][];
            fanIn = new int[layers];
            fanOut = new int[layers];
            int in = 2;
            int widest = 2;
            for (int l = 0; l < layers; l++) {
                Npz.Array wl = arrays.get("W" + l);
                Npz.Array bl = arrays.get("b" + l);
                if (bl == null || wl.data == null || bl.data == null || wl.shape.length != 2
                        || wl.shape[0] != in || bl.size() != wl.shape[1]) {
                    throw new IOException(name + ": layer " + l + " shapes do not chain from " + in);
                }
                if (!wl.isFloat() || !bl.isFloat()) {
                    throw new IOException(name + ": layer " + l + " weights must be floating point");
                }
                w[l] = wl.data;
                b[l] = bl.data;
                fanIn[l] = in;
                fanOut[l] = wl.shape[1];
                in = wl.shape[1];
                widest = Math.max(widest, in);
            }
            if (in != 2) {
                throw new IOException(name + ": last layer has " + in + " outputs, must be 2");
            }
            width = widest;
            log1p = log1pTransform(meta.get("input_transform"), name);
            offset = pair(meta.get("input_offset"), 0.0, "input_offset", name);
            scale = pair(meta.get("input_scale"), 1.0, "input_scale", name);
            if (!(scale[0] > 0 && scale[1] > 0)) {
                throw new IOException(name + ": input_scale must be > 0");
            }
        }

        @Override
        public double pLos(double de, double dr) {
            return forward(de, dr, new double[width], new double[width]);
        }

        @Override
        public void pLos(double[] de, double[] dr, double[] out) {
            double[] a = new double[width]; // two work rows for the whole batch
            double[] b = new double[width];
            for (int k = 0; k < de.length; k++) {
                out[k] = forward(de[k], dr[k], a, b);
            }
        }

        private double forward(double de, double dr, double[] h, double[] next) {
            double x0 = log1p ? Math.log1p(Math.max(de, 0.0)) : de;
            double x1 = log1p ? Math.log1p(Math.max(dr, 0.0)) : dr;
            h[0] = (x0 - offset[0]) / scale[0];
            h[1] = (x1 - offset[1]) / scale[1];
            int last = w.length - 1;
            for (int l = 0; l <= last; l++) {
                int nIn = fanIn[l];
                int nOut = fanOut[l];
                double[] wl = w[l];
                for (int j = 0; j < nOut; j++) {
                    double acc = b[l][j];
                    for (int k = 0; k < nIn; k++) {
                        acc += h[k] * wl[k * nOut + j];
                    }
                    next[j] = (l < last && acc < 0) ? 0.0 : acc;
                }
                double[] t = h;
                h = next;
                next = t;
            }
            // two-class softmax is the logistic of the logit difference; clamp keeps exp finite
            double diff = Math.max(-60.0, Math.min(60.0, h[1] - h[0]));
            return 1.0 / (1.0 + Math.exp(diff));
        }
    }

    /**
     * Bilinear table in the transformed coordinate, clamped outside. The axes may be uniform
     * or thinned (meta {@code fine_grid}: nodes of a finer uniform grid, docs/FORMATS.md);
     * either way the cell is found by bisection on the transformed nodes and the position in
     * it is linear in the transformed coordinate. A uint16 table stays uint16 (2 bytes a node).
     */
    static final class Lut extends LosClassifier {
        private final char[] quantised; // row-major (n_de, n_dr), p = q / 65535; or null
        private final float[] table;    // row-major (n_de, n_dr), for float files; or null
        private final int nDe;
        private final int nDr;
        private final boolean log1p;
        private final double[] tDe;     // the axes in the transformed coordinate
        private final double[] tDr;

        Lut(Map<String, Npz.Array> arrays, Map<String, Object> meta, String name) throws IOException {
            Npz.Array de = arrays.get("de_axis");
            Npz.Array dr = arrays.get("dr_axis");
            Npz.Array p = arrays.get("p_los");
            if (de == null || dr == null || p == null || de.data == null || dr.data == null) {
                throw new IOException(name + ": lut file needs de_axis, dr_axis (floats) and p_los");
            }
            nDe = de.size();
            nDr = dr.size();
            if (nDe < 2 || nDr < 2 || p.shape.length != 2 || p.shape[0] != nDe || p.shape[1] != nDr) {
                throw new IOException(name + ": p_los shape does not match the axes");
            }
            log1p = log1pTransform(meta.get("axis_transform"), name);
            if ("<u2".equals(p.dtype)) { // quantised: p = q / 65535 (docs/FORMATS.md)
                quantised = p.u2;
                table = null;
            } else if (p.isFloat()) {
                quantised = null;
                table = new float[p.data.length];
                for (int k = 0; k < table.length; k++) {
                    table[k] = (float) p.data[k];
                }
            } else {
                throw new IOException(name + ": p_los has dtype " + p.dtype + ", must be <u2 or float");
            }
            tDe = transformed(de.data, name);
            tDr = transformed(dr.data, name);
        }

        private double[] transformed(double[] axis, String name) throws IOException {
            double[] t = new double[axis.length];
            for (int i = 0; i < axis.length; i++) {
                t[i] = t(axis[i]);
                if (i > 0 && !(t[i] > t[i - 1])) {
                    throw new IOException(name + ": axes must be increasing");
                }
            }
            return t;
        }

        private double t(double d) {
            return log1p ? Math.log1p(d) : d;
        }

        /** Lower node of the cell holding {@code x} (clamped), by bisection. */
        private static int cell(double[] t, double x) {
            int lo = 0;
            int hi = t.length - 1; // invariant: t[lo] <= x < t[hi], or x clamped to an end
            if (x <= t[0]) {
                return 0;
            }
            if (x >= t[hi]) {
                return hi - 1; // the last node belongs to the last cell
            }
            while (hi - lo > 1) {
                int mid = (lo + hi) >>> 1;
                if (t[mid] <= x) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return lo;
        }

        private double at(int k) {
            return quantised != null ? quantised[k] / 65535.0 : table[k];
        }

        @Override
        public double pLos(double de, double dr) {
            double x = Math.min(Math.max(t(Math.max(de, 0.0)), tDe[0]), tDe[nDe - 1]);
            double y = Math.min(Math.max(t(Math.max(dr, 0.0)), tDr[0]), tDr[nDr - 1]);
            int i = cell(tDe, x);
            int j = cell(tDr, y);
            double fu = (x - tDe[i]) / (tDe[i + 1] - tDe[i]);
            double fv = (y - tDr[j]) / (tDr[j + 1] - tDr[j]);
            int k = i * nDr + j;
            double lo = at(k) + fv * (at(k + 1) - at(k));
            double hi = at(k + nDr) + fv * (at(k + nDr + 1) - at(k + nDr));
            return lo + fu * (hi - lo);
        }
    }

    /**
     * Reads "de dr" lines from stdin and prints, per line, p_LOS from each file named in
     * {@code args} (space separated). {@code --stream} reads the files through the
     * InputStream path (the one Android assets use) instead of random access.
     */
    public static void main(String[] args) throws IOException {
        boolean stream = args.length > 0 && "--stream".equals(args[0]);
        int first = stream ? 1 : 0;
        if (args.length <= first) {
            System.err.println("usage: LosClassifier [--stream] FILE.npz... < pairs   (lines: de dr)");
            System.exit(2);
        }
        LosClassifier[] clfs = new LosClassifier[args.length - first];
        for (int a = first; a < args.length; a++) {
            File f = new File(args[a]);
            if (stream) {
                try (InputStream in = new java.io.FileInputStream(f)) {
                    clfs[a - first] = load(in, f.getName());
                }
            } else {
                clfs[a - first] = load(f);
            }
        }
        BufferedReader in = new BufferedReader(new InputStreamReader(System.in, StandardCharsets.UTF_8));
        java.util.ArrayList<double[]> pairs = new java.util.ArrayList<>();
        for (String line = in.readLine(); line != null; line = in.readLine()) {
            String[] f = line.trim().split("\\s+");
            if (f.length >= 2) {
                pairs.add(new double[] {Double.parseDouble(f[0]), Double.parseDouble(f[1])});
            }
        }
        int n = pairs.size();
        double[] de = new double[n];
        double[] dr = new double[n];
        for (int k = 0; k < n; k++) {
            de[k] = pairs.get(k)[0];
            dr[k] = pairs.get(k)[1];
        }
        double[][] p = new double[clfs.length][n];
        for (int c = 0; c < clfs.length; c++) {
            clfs[c].pLos(de, dr, p[c]); // the batch path
        }
        PrintStream out = new PrintStream(System.out, false, "UTF-8");
        StringBuilder row = new StringBuilder();
        for (int k = 0; k < n; k++) {
            row.setLength(0);
            for (int c = 0; c < clfs.length; c++) {
                row.append(String.format(Locale.ROOT, "%.9f ", p[c][k]));
            }
            out.println(row.toString().trim());
        }
        out.flush();
    }
}
