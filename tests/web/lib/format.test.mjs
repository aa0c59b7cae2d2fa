// lib/format.js: the dash of a missing value, percentages, local dates and counts.
import assert from 'node:assert/strict';
import { test } from 'node:test';

import { DASH, dateTime, orDash, percent, plural } from '../../../web/lib/format.js';

test('a missing value is the dash; a present one is formatted, zero included', () => {
  assert.equal(orDash(null), DASH);
  assert.equal(orDash(undefined, (v) => v.toFixed(1)), DASH);
  assert.equal(orDash(0), '0');
  assert.equal(orDash(2.345, (v) => v.toFixed(2)), '2.35');
  assert.equal(orDash('ann'), 'ann');
});

test('percentages round to whole points unless asked for digits', () => {
  assert.equal(percent(0), '0%');
  assert.equal(percent(0.256), '26%');
  assert.equal(percent(1.25), '125%');
  assert.equal(percent(0.256, 1), '25.6%');
  assert.equal(percent(1, 1), '100.0%');
});

test('a server time reads in local time; none is the dash', () => {
  const iso = '2026-12-18T11:30:00Z';
  assert.equal(dateTime(iso), new Date(iso).toLocaleString());
  assert.equal(dateTime(null), DASH);
  assert.equal(dateTime(undefined), DASH);
});

test('counts come with their noun, plural but for one', () => {
  assert.equal(plural(0, 'video'), '0 videos');
  assert.equal(plural(1, 'video'), '1 video');
  assert.equal(plural(12, 'track'), '12 tracks');
});
