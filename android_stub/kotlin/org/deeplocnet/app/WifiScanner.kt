// REFERENCE CODE - NOT BUILT HERE (no Android SDK in this repository's CI).
package org.deeplocnet.app

import android.Manifest
import android.content.BroadcastReceiver
import android.content.Context
import android.content.Intent
import android.content.IntentFilter
import android.net.wifi.ScanResult
import android.net.wifi.WifiManager
import android.os.SystemClock
import androidx.annotation.RequiresPermission
import org.json.JSONArray
import org.json.JSONObject

/**
 * Requests WiFi scans within Android's budget and turns each result set into a bridge scan line.
 *
 * Android 9+ throttles foreground apps to 4 `startScan()` calls per 2 minutes (background: 1 per
 * 30 minutes); extra calls fail and return cached results. So this asks at most every
 * [minIntervalMs] (30 s by default) and also forwards results that another app's scan
 * delivered (the broadcast fires for those too) - free fixes between our own scans.
 *
 * Time: the bridge refuses lines whose `t` goes backwards, so every line is stamped with
 * `SystemClock.elapsedRealtimeNanos()` when it is handed over, on the main thread (where this
 * receiver and StepDetector's sensor callbacks both run), and the bridge's single worker keeps
 * that order. `ScanResult.timestamp` (when the radio last saw the AP, often seconds earlier) is
 * only used to drop a result set already forwarded.
 */
class WifiScanner(
    private val context: Context,
    private val send: (String) -> Unit,
    private val minIntervalMs: Long = 30_000,
) {
    private val wifi = context.applicationContext.getSystemService(Context.WIFI_SERVICE) as WifiManager
    private var lastRequest = 0L
    private var lastDeliveredUs = 0L

    private val receiver = object : BroadcastReceiver() {
        @Suppress("MissingPermission")   // checked before register()
        override fun onReceive(c: Context, intent: Intent) {
            // EXTRA_RESULTS_UPDATED is false when the scan failed (throttled): results are stale
            if (!intent.getBooleanExtra(WifiManager.EXTRA_RESULTS_UPDATED, false)) return
            forward(wifi.scanResults)
        }
    }

    @RequiresPermission(allOf = [Manifest.permission.ACCESS_FINE_LOCATION,
                                 Manifest.permission.ACCESS_WIFI_STATE,
                                 Manifest.permission.CHANGE_WIFI_STATE])
    fun start() {
        context.registerReceiver(receiver, IntentFilter(WifiManager.SCAN_RESULTS_AVAILABLE_ACTION))
        requestScan()
    }

    fun stop() = context.unregisterReceiver(receiver)

    /** Call from a timer (e.g. every 30 s); it refuses to spend more than the budget. */
    @Suppress("DEPRECATION")   // startScan is deprecated but still the only way to ask for a scan
    fun requestScan(): Boolean {
        val now = SystemClock.elapsedRealtime()
        if (now - lastRequest < minIntervalMs) return false
        lastRequest = now
        return wifi.startScan()
    }

    private fun forward(results: List<ScanResult>) {
        if (results.isEmpty()) return
        val newestUs = results.maxOf { it.timestamp }
        if (newestUs <= lastDeliveredUs) return      // the same cached set again
        lastDeliveredUs = newestUs
        val arr = JSONArray()
        for (r in results) {
            arr.put(JSONObject()
                .put("bssid", r.BSSID)                 // lower case on Android; the bridge lowercases anyway
                .put("level", r.level)                 // dBm
                .put("frequency", r.frequency))        // MHz, sets the AP's FSPL frequency
        }
        val t = SystemClock.elapsedRealtimeNanos() / 1e9
        val line = JSONObject().put("type", "scan").put("t", t).put("results", arr)
        send(line.toString())
    }
}
