// REFERENCE CODE - NOT BUILT HERE (no Android SDK in this repository's CI). The logic it calls,
// StepDetector.kt, is plain Kotlin and is built and tested (tests/test_android_kotlin.py).
package org.deeplocnet.app

import android.hardware.Sensor
import android.hardware.SensorEvent
import android.hardware.SensorEventListener
import android.hardware.SensorManager
import android.os.SystemClock
import org.json.JSONObject
import kotlin.math.PI

/**
 * Pedestrian dead reckoning on the phone: [StepDetector] on the accelerometer, Weinberg's length,
 * heading from the rotation vector; one bridge step line per step.
 *
 * Heading: the rotation-vector azimuth (clockwise from north, [azimuthFromRotationVector], the
 * formula of SensorManager.getOrientation) mapped into the map frame by [mapXBearingRad], the
 * compass bearing of the map's +x axis (pi/2 for a map with x east):
 * heading = mapXBearingRad - azimuth, counter-clockwise from +x. A step's heading is the mean of
 * the (unwrapped) headings since the previous step, as runtime/pdr.py's PDR does; a remaining
 * offset to the map is the filter's heading state.
 * Lines are stamped with `SystemClock.elapsedRealtimeNanos()` at hand-over, like WifiScanner's,
 * so the two streams interleave in order (both callbacks run on the main thread by default).
 */
class StepSensor(
    private val sensors: SensorManager,
    private val send: (String) -> Unit,
    private val mapXBearingRad: Double = PI / 2,
    private val weinbergK: Double = StepDetector.WEINBERG_K
) : SensorEventListener {
    private val detector = StepDetector()
    private var heading = 0.0
    private var hasHeading = false
    private var headingSum = 0.0
    private var headingCount = 0

    fun start() {
        sensors.getDefaultSensor(Sensor.TYPE_ACCELEROMETER)?.let {
            sensors.registerListener(this, it, SensorManager.SENSOR_DELAY_GAME)   // ~50 Hz
        }
        sensors.getDefaultSensor(Sensor.TYPE_ROTATION_VECTOR)?.let {
            sensors.registerListener(this, it, SensorManager.SENSOR_DELAY_GAME)
        }
    }

    fun stop() = sensors.unregisterListener(this)

    override fun onSensorChanged(e: SensorEvent) {
        when (e.sensor.type) {
            Sensor.TYPE_ROTATION_VECTOR -> onRotation(e)
            Sensor.TYPE_ACCELEROMETER -> onAccel(e)
        }
    }

    private fun onRotation(e: SensorEvent) {
        val w = if (e.values.size > 3) e.values[3].toDouble() else Double.NaN
        val az = azimuthFromRotationVector(e.values[0].toDouble(), e.values[1].toDouble(),
            e.values[2].toDouble(), w)
        val h = mapXBearingRad - az
        if (!h.isFinite()) return
        // unwrap against the previous heading (the nearest 2*pi multiple)
        heading = if (hasHeading) heading + Math.IEEEremainder(h - heading, 2 * PI) else h
        hasHeading = true
        headingSum += heading
        headingCount++
    }

    private fun onAccel(e: SensorEvent) {
        val step = detector.feed(e.timestamp / 1e9, e.values[0].toDouble(), e.values[1].toDouble(),
            e.values[2].toDouble()) ?: return
        val h = if (headingCount > 0) headingSum / headingCount else heading
        headingSum = 0.0
        headingCount = 0
        val t = SystemClock.elapsedRealtimeNanos() / 1e9
        // the bridge's step line (android_stub/protocol.py): t, length, heading_rad
        send(JSONObject().put("type", "step").put("t", t)
            .put("length", weinbergLength(step.aMax, step.aMin, weinbergK))
            .put("heading_rad", Math.IEEEremainder(h, 2 * PI)).toString())
    }

    override fun onAccuracyChanged(sensor: Sensor, accuracy: Int) = Unit
}
