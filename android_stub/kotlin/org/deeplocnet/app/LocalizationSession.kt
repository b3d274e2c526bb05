// REFERENCE CODE - NOT BUILT HERE (no Android SDK in this repository's CI).
package org.deeplocnet.app

import android.content.Context
import android.hardware.SensorManager
import android.os.Handler
import android.os.Looper

/**
 * Wires the pieces together: steps and scans in, poses out.
 *
 *     // after ACCESS_FINE_LOCATION is granted (ActivityResultContracts.RequestPermission)
 *     session = LocalizationSession(this, mapXBearingRad = Math.toRadians(90.0)) { pose ->
 *         mapView.showPosition(pose.x, pose.y, pose.cov)
 *     }
 *     session.start()          // onResume
 *     session.stop()           // onPause: scans and sensors off, the filter state kept
 *
 * `assets/aps.json` holds the AP map ({"bssid","x","y"[,"z"]} in map metres); `assets/lut.npz`
 * the classifier for mode "sc" (omit both for mode "nc").
 */
class LocalizationSession(
    context: Context,
    mapXBearingRad: Double,
    mode: String = "sc",
    private val onPose: (DeepLocNetBridge.Pose) -> Unit,
) {
    private val main = Handler(Looper.getMainLooper())
    private val bridge = DeepLocNetBridge(
        context,
        onPose = { p -> main.post { onPose(p) } },
        onError = { e -> android.util.Log.w("DeepLocNet", e) },
    )
    private val scanner = WifiScanner(context, bridge::send)
    private val steps = StepSensor(
        context.getSystemService(Context.SENSOR_SERVICE) as SensorManager, bridge::send,
        mapXBearingRad,
    )
    private val tick = object : Runnable {
        override fun run() {
            scanner.requestScan()                 // refuses itself inside the 30 s budget
            main.postDelayed(this, 5_000)
        }
    }

    init {
        val aps = context.assets.open("aps.json").bufferedReader().use { it.readText() }
        bridge.configure(aps, mode = mode, modelAsset = if (mode == "nc") null else "lut.npz")
    }

    @Suppress("MissingPermission")
    fun start() {
        scanner.start()
        steps.start()
        main.post(tick)
    }

    fun stop() {
        main.removeCallbacks(tick)
        steps.stop()
        scanner.stop()
    }

    fun close() {
        stop()
        bridge.close()
    }
}
