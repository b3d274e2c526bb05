// REFERENCE CODE - NOT BUILT HERE (no Android SDK in this repository's CI).
// Compiles against Chaquopy 15+ (com.chaquo.python) and the Android SDK; see android_stub/README.md.
package org.deeplocnet.app

import android.content.Context
import com.chaquo.python.Kwarg
import com.chaquo.python.PyObject
import com.chaquo.python.Python
import com.chaquo.python.android.AndroidPlatform
import org.json.JSONArray
import org.json.JSONObject
import java.io.File
import java.util.concurrent.ExecutorService
import java.util.concurrent.Executors

/**
 * The Kotlin side of deeplocnet.android_stub.bridge: one Python `Bridge` object, fed JSON lines.
 *
 * Every call runs on one background thread (Python holds a global lock, and a scan costs about
 * a millisecond with 1000 particles: keep it off the main thread, but one thread is plenty).
 * Answers come back through [onPose] / [onError] on that thread; post to the UI yourself.
 *
 *     val bridge = DeepLocNetBridge(context, onPose = { p -> ... }, onError = { e -> Log.w(TAG, e) })
 *     bridge.configure(apsJson = context.assets.open("aps.json").reader().readText(), mode = "nc")
 *     // or, with a calibrated AP map and floor map in the assets: bridge.configurePhone(start = tap)
 *     bridge.send(motionLine)      // from StepDetector
 *     bridge.send(scanLine)        // from WifiScanner
 */
class DeepLocNetBridge(
    context: Context,
    private val onPose: (Pose) -> Unit,
    private val onError: (String) -> Unit,
) {
    data class Pose(val t: Double, val x: Double, val y: Double, val z: Double?,
                    val cov: Array<DoubleArray>, val nUsed: Int, val nUnknown: Int)

    private val appContext = context.applicationContext
    private val worker: ExecutorService = Executors.newSingleThreadExecutor()
    private lateinit var bridge: PyObject

    init {
        worker.execute {
            if (!Python.isStarted()) Python.start(AndroidPlatform(appContext))
            bridge = Python.getInstance()
                .getModule("deeplocnet.android_stub.bridge")
                .callAttr("Bridge", Kwarg("model_dir", appContext.filesDir.path))  // "model" is confined there
        }
    }

    /**
     * Sends the config line. [apsJson] is a JSON array of {"bssid","x","y"[,"z"]} in map metres.
     * For mode "sc"/"hc" the classifier is copied out of the APK's assets (Python reads files).
     */
    fun configure(apsJson: String, algo: String = "pf", mode: String = "nc",
                  nParticles: Int = 1000, seed: Int? = null, modelAsset: String? = "lut.npz") {
        val cfg = JSONObject()
            .put("type", "config").put("aps", JSONArray(apsJson))
            .put("algo", algo).put("mode", mode).put("n_particles", nParticles)
        if (seed != null) cfg.put("seed", seed)
        if (mode != "nc" && modelAsset != null) cfg.put("model", assetToFile(modelAsset).path)
        send(cfg.toString())
    }

    /**
     * Sends the real-phone config (android_stub/README.md, "The real-phone filter"): a calibrated
     * AP map (`deeplocnet calibrate`'s apmap.json) and, optionally, a floor-map file
     * (`python -m deeplocnet.android_stub.floor_map`), both copied out of the APK's assets into
     * the bridge's folder. [start] is the user's tap in map metres (x, y), or null: the cloud then
     * starts over the floor's free cells, weighed by the first scans' nearest survey fingerprints
     * ([fingerprintsAsset]: `deeplocnet calibrate --fingerprints`; null for none). Feed it step
     * lines (StepDetector) and scan lines.
     */
    fun configurePhone(apmapAsset: String = "apmap.json", floorMapAsset: String? = "floor_map.npz",
                       start: DoubleArray? = null, algo: String = "pf", nParticles: Int = 1000,
                       seed: Int? = null, fingerprintsAsset: String? = "fingerprints.npz") {
        val cfg = JSONObject()
            .put("type", "config").put("apmap", assetToFile(apmapAsset).name)
            .put("algo", algo).put("n_particles", nParticles)
        if (floorMapAsset != null) cfg.put("floor_map", assetToFile(floorMapAsset).name)
        // without a tap the first scans' nearest survey fingerprints weigh the cloud (measured
        // with 10x the particles of a known start: pass nParticles accordingly)
        if (start == null && fingerprintsAsset != null) cfg.put("fingerprints", assetToFile(fingerprintsAsset).name)
        if (start != null) cfg.put("initial_position", JSONArray(start.toList()))
        if (seed != null) cfg.put("seed", seed)
        send(cfg.toString())
    }

    /** Queues one line; motion and step lines answer nothing, scans answer a pose. */
    fun send(line: String) {
        worker.execute {
            val answer: String = bridge.callAttr("handle", line)?.toString() ?: return@execute
            val obj = JSONObject(answer)
            when {
                obj.has("error") -> onError(obj.getString("error"))
                obj.has("x") -> onPose(parsePose(obj))
                // {"ok": "config" | "reset"}: nothing to do
            }
        }
    }

    fun reset() = send("""{"type":"reset"}""")

    fun close() = worker.shutdown()

    private fun parsePose(o: JSONObject): Pose {
        val c = o.getJSONArray("cov")
        val cov = Array(c.length()) { i ->
            val row = c.getJSONArray(i)
            DoubleArray(row.length()) { j -> row.getDouble(j) }
        }
        return Pose(o.getDouble("t"), o.getDouble("x"), o.getDouble("y"),
                    if (o.isNull("z")) null else o.getDouble("z"),   // null in 2D
                    cov, o.getInt("n_used"), o.optInt("n_unknown"))
    }

    private fun assetToFile(name: String): File {
        val out = File(appContext.filesDir, name)
        if (!out.exists()) {
            appContext.assets.open(name).use { input -> out.outputStream().use { input.copyTo(it) } }
        }
        return out
    }
}
