// How values read on screen, one way each: a missing value is a dash, a fraction a
// percentage, a server time the browser's local date and time, a count comes with its noun.
// Pure functions; the views put what they return in as text.

/** What a value that is not there (null or undefined) reads as. */
export const DASH = '–';

/** `format(value)`, or the dash when there is no value. */
export const orDash = (value, format = String) => (value === null || value === undefined
  ? DASH : format(value));

/** A fraction as a percentage: percent(0.256) is "26%", percent(0.256, 1) is "25.6%". */
export const percent = (fraction, digits = 0) => `${(100 * fraction).toFixed(digits)}%`;

/** An ISO time from the API in the browser's local date and time; the dash when none. */
export const dateTime = (iso) => (iso ? new Date(iso).toLocaleString() : DASH);

/** "1 video", "2 videos". */
export const plural = (n, noun) => `${n} ${noun}${n === 1 ? '' : 's'}`;
