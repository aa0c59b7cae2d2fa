// What the server's statuses mean to the client. A job (an export, an import, pre-labels,
// accepting a suggestion) is queued, running, then done or failed; a video's ingest
// (`status`) and its optical flow (`flow_status`) end as ready or failed.

/** Is a job with this status still to end (queued or running)? */
export const jobRunning = (status) => status === 'queued' || status === 'running';

/** Has a video's ingest or flow with this status ended (ready or failed)? */
export const settled = (status) => status === 'ready' || status === 'failed';
