// REFERENCE CODE - NOT BUILT HERE (no Android SDK in this repository's CI).
package org.deeplocnet.app

import android.hardware.Sensor
import android.hardware.SensorEvent
import android.hardware.SensorEventListener
import android.hardware.SensorManager
import android.os.SystemClock
import org.json.JSONObject
import kotlin.math.PI
import kotlin.math.pow
import kotlin.math.sqrt

/**
 * Pedestrian dead reckoning: steps from the accelerometer, heading from the rotation vector,
 * one bridge step line per step.
 *
 * Steps: the acceleration magnitude is low-passed; a step is a peak above [peakThreshold]
 * (m/s^2 over gravity) at least [minStepNs] after the previous one. Length: Weinberg's
 * estimate K * (a_max - a_min)^(1/4) over the step (K ~ 0.45-0.5, calibrate per user).
 * Heading: the rotation-vector azimuth (clockwise from north) mapped into the map frame by
 * [mapXBearingRad], the compass bearing of the map's +x axis:
 * heading_rad = mapXBearingRad - azimuth (counter-clockwise from +x, what the bridge expects).
 * Lines are stamped with `SystemClock.elapsedRealtimeNanos()` at hand-over, like WifiScanner's,
 * so the two streams interleave in order (both callbacks run on the main thread by default).
 */
class StepDetector(
    private val sensors: SensorManager,
    private val send: (String) -> Unit,
    private val mapXBearingRad: Double,
    private val weinbergK: Double = 0.48,
    private val peakThreshold: Double = 1.2,
    private val minStepNs: Long = 300_000_000,
) : SensorEventListener {
    private var smooth = 0.0
    private var prev = 0.0
    private var rising = false
    private var lastStepNs = 0L
    private var aMin = Double.MAX_VALUE
    private var aMax = -Double.MAX_VALUE
    private var azimuth = 0.0
    private val rot = FloatArray(9)
    private val orient = FloatArray(3)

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
            Sensor.TYPE_ROTATION_VECTOR -> {
                SensorManager.getRotationMatrixFromVector(rot, e.values)
                SensorManager.getOrientation(rot, orient)
                azimuth = orient[0].toDouble()                 // radians, clockwise from north
            }
            Sensor.TYPE_ACCELEROMETER -> onAccel(e)
        }
    }

    private fun onAccel(e: SensorEvent) {
        val (x, y, z) = Triple(e.values[0].toDouble(), e.values[1].toDouble(), e.values[2].toDouble())
        val a = sqrt(x * x + y * y + z * z) - SensorManager.GRAVITY_EARTH
        smooth += 0.25 * (a - smooth)                          // first-order low-pass, ~5 Hz at 50 Hz
        aMin = minOf(aMin, smooth)
        aMax = maxOf(aMax, smooth)
        val falling = smooth < prev
        if (rising && falling && prev > peakThreshold && e.timestamp - lastStepNs > minStepNs) {
            val length = weinbergK * (aMax - aMin).coerceAtLeast(0.0).pow(0.25)
            val heading = wrap(mapXBearingRad - azimuth)
            val t = SystemClock.elapsedRealtimeNanos() / 1e9
            send(JSONObject().put("type", "step").put("t", t)
                .put("length", length).put("heading_rad", heading).toString())
            lastStepNs = e.timestamp
            aMin = Double.MAX_VALUE
            aMax = -Double.MAX_VALUE
        }
        rising = !falling
        prev = smooth
    }

    override fun onAccuracyChanged(sensor: Sensor, accuracy: Int) = Unit

    private fun wrap(a: Double): Double {
        var h = a
        while (h > PI) h -= 2 * PI
        while (h <= -PI) h += 2 * PI
        return h
    }
}
