// PLAIN KOTLIN - BUILT AND TESTED HERE (tests/test_android_kotlin.py: kotlinc, then the same step
// times as deeplocnet.runtime.pdr.StepDetector on a real trace). No Android imports: the sensor
// glue is StepSensor.kt.
package org.deeplocnet.app

import java.io.File
import kotlin.math.PI
import kotlin.math.atan2
import kotlin.math.exp
import kotlin.math.sqrt

/** One detected step: the peak's time (s) and the filtered magnitude's max and min over the step. */
data class Step(val t: Double, val aMax: Double, val aMin: Double)

/**
 * Steps from accelerometer samples: a port of `runtime/pdr.py`'s `StepDetector`, same algorithm,
 * same constants, same double arithmetic in the same order.
 *
 * The acceleration magnitude is low-passed by a first-order filter whose coefficient follows each
 * sample's time step ([lowpassHz]); a step is a local maximum of the filtered signal whose rise
 * above the lowest value since the previous step (the swing) is at least
 * max([minSwing], [adaptFrac] * recent swing), at least [minStepIntervalS] after the previous
 * step. The recent swing is an average over accepted steps (rate [swingRate]), forgotten after
 * [idleResetS] without a step; a gap over [gapResetS] restarts the filter. Samples with NaN/inf
 * values or a time not after the previous sample's are skipped and counted in [nBad].
 */
class StepDetector(
    val lowpassHz: Double = LOWPASS_HZ,
    val minStepIntervalS: Double = MIN_STEP_INTERVAL_S,
    val minSwing: Double = MIN_SWING,
    val adaptFrac: Double = ADAPT_FRAC,
    val swingRate: Double = SWING_RATE,
    val idleResetS: Double = IDLE_RESET_S,
    val gapResetS: Double = GAP_RESET_S
) {
    companion object {
        // the constants of runtime/pdr.py (measured there; keep both in step)
        const val LOWPASS_HZ = 2.0
        const val MIN_STEP_INTERVAL_S = 0.4
        const val MIN_SWING = 2.0
        const val ADAPT_FRAC = 0.5
        const val SWING_RATE = 0.25
        const val IDLE_RESET_S = 5.0
        const val GAP_RESET_S = 0.5
        const val WEINBERG_K = 0.44
    }

    var nBad = 0L
        private set
    var nSamples = 0L
        private set
    var nSteps = 0L
        private set

    private var tLast = Double.NEGATIVE_INFINITY
    private var f = 0.0
    private var fPrev = 0.0
    private var tPrev = Double.NEGATIVE_INFINITY
    private var rising = false
    private var started = false
    private var valley = Double.POSITIVE_INFINITY
    private var tStep = Double.NEGATIVE_INFINITY
    private var swingAvg = 0.0

    /** Forget the signal (counters are kept). */
    fun reset() {
        tLast = Double.NEGATIVE_INFINITY
        f = 0.0
        fPrev = 0.0
        tPrev = Double.NEGATIVE_INFINITY
        rising = false
        started = false
        valley = Double.POSITIVE_INFINITY
        tStep = Double.NEGATIVE_INFINITY
        swingAvg = 0.0
    }

    /** One sample (seconds, m/s^2); returns the step it closes, if any. */
    fun feed(t: Double, ax: Double, ay: Double, az: Double): Step? {
        if (!(t.isFinite() && ax.isFinite() && ay.isFinite() && az.isFinite()) || t <= tLast) {
            nBad++
            return null
        }
        nSamples++
        val m = sqrt(ax * ax + ay * ay + az * az)
        val dt = t - tLast
        tLast = t
        if (!started || dt > gapResetS) {
            started = true
            f = m
            fPrev = m
            tPrev = t
            rising = false
            valley = m
            return null
        }
        val alpha = 1.0 - exp(-2.0 * PI * lowpassHz * dt)
        val fNew = f + alpha * (m - f)
        var out: Step? = null
        if (t - tStep > idleResetS) swingAvg = 0.0
        if (rising && fNew < fPrev) {
            val peak = fPrev
            val swing = peak - valley
            val need = maxOf(minSwing, adaptFrac * swingAvg)
            if (swing >= need && tPrev - tStep >= minStepIntervalS) {
                out = Step(tPrev, peak, valley)
                swingAvg += swingRate * (swing - swingAvg)
                tStep = tPrev
                valley = fNew
                nSteps++
            }
        }
        if (fNew < valley) valley = fNew
        if (fNew > fPrev) rising = true else if (fNew < fPrev) rising = false
        fPrev = fNew
        f = fNew
        tPrev = t
        return out
    }
}

/** Weinberg's step length k * (aMax - aMin)^(1/4), metres; a negative or non-finite swing gives 0. */
fun weinbergLength(aMax: Double, aMin: Double, k: Double = StepDetector.WEINBERG_K): Double {
    val swing = aMax - aMin
    return if (swing.isFinite() && swing > 0) k * sqrt(sqrt(swing)) else 0.0
}

/**
 * Android's azimuth (rad, clockwise from north) of a rotation vector, as
 * SensorManager.getRotationMatrixFromVector + getOrientation give it; w defaults to
 * sqrt(1 - x^2 - y^2 - z^2) as Android does.
 */
fun azimuthFromRotationVector(x: Double, y: Double, z: Double, w: Double = Double.NaN): Double {
    var qw = if (w.isNaN()) sqrt(maxOf(0.0, 1.0 - x * x - y * y - z * z)) else w
    var n = sqrt(x * x + y * y + z * z + qw * qw)
    if (!(n > 0)) n = 1.0
    val qx = x / n
    val qy = y / n
    val qz = z / n
    qw /= n
    return atan2(2.0 * (qx * qy - qz * qw), 1.0 - 2.0 * (qx * qx + qz * qz))
}

/** Map-frame heading (counter-clockwise from +x = east), wrapped to (-pi, pi]. */
fun headingFromAzimuth(azimuth: Double): Double = Math.IEEEremainder(PI / 2 - azimuth, 2 * PI)

/**
 * Command line for the parity test: `StepDetectorKt samples.csv` reads `t,ax,ay,az` lines
 * (a header line is allowed) and prints one `t,a_max,a_min` line per step (17 significant digits).
 */
fun main(args: Array<String>) {
    require(args.size == 1) { "usage: StepDetectorKt samples.csv" }
    val det = StepDetector()
    val out = StringBuilder()
    File(args[0]).forEachLine { line ->
        val p = line.split(',')
        val v = if (p.size == 4) p.map { it.trim().toDoubleOrNull() } else null
        if (v != null && v.all { it != null }) {
            det.feed(v[0]!!, v[1]!!, v[2]!!, v[3]!!)?.let { s ->
                out.append("%.17g,%.17g,%.17g\n".format(java.util.Locale.ROOT, s.t, s.aMax, s.aMin))
            }
        }
    }
    print(out)
    System.err.println("samples=${det.nSamples} bad=${det.nBad} steps=${det.nSteps}")
}
