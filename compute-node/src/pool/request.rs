//! Reading a solve request from a query's payload, strictly: every refusal carries the
//! request id when the bytes still decode (`decode_unvalidated`), 0 otherwise, and a reason.

use atoc_protocol::{MessageKind, SolveRequest, WireFormat, decode_unvalidated};

/// A request refused before it reaches a worker.
#[derive(Debug, Clone, PartialEq)]
pub struct Refusal {
    /// The request's id if it could be read, else 0.
    pub request_id: u64,
    pub reason: String,
    /// The reason's short stable name, for counters (`malformed`, `non_finite`, …).
    pub kind: &'static str,
    /// Format of the reply (the request's, when known).
    pub format: WireFormat,
}

/// The format named by an encoding string, if any; `None` for an absent or foreign encoding
/// (e.g. Zenoh's default `zenoh/bytes` from a tool that sets none), which is then read in
/// the node's own format. A schema naming another message type is refused.
fn format_of(encoding: Option<&str>) -> Result<Option<WireFormat>, String> {
    let Some(enc) = encoding else {
        return Ok(None);
    };
    match WireFormat::from_encoding(enc) {
        Ok((_, Some(kind))) if kind != MessageKind::SolveRequest => Err(format!(
            "encoding {enc:?} announces a {kind}, expected a SolveRequest"
        )),
        Ok((format, _)) => Ok(Some(format)),
        Err(_) => Ok(None),
    }
}

/// Decodes and checks a request: shape and version, then [`SolveRequest::validate`] (finite
/// values, `horizon ≥ 1`, warm start of `2N`), then `horizon ≤ max_horizon`.
pub fn parse_request(
    payload: Option<&[u8]>,
    encoding: Option<&str>,
    node_format: WireFormat,
    max_horizon: usize,
) -> Result<(SolveRequest, WireFormat), Refusal> {
    let refuse = |request_id, kind, reason: String, format| Refusal {
        request_id,
        reason,
        kind,
        format,
    };
    let format = match format_of(encoding) {
        Ok(f) => f.unwrap_or(node_format),
        Err(reason) => return Err(refuse(0, "wrong_type", reason, node_format)),
    };
    let Some(bytes) = payload else {
        return Err(refuse(
            0,
            "no_payload",
            "query without payload".into(),
            format,
        ));
    };
    let msg = decode_unvalidated(bytes, format)
        .map_err(|e| refuse(0, e.reason(), format!("undecodable request: {e}"), format))?;
    let kind = msg.kind();
    let req = match msg {
        atoc_protocol::Message::SolveRequest(r) => r,
        _ => {
            return Err(refuse(
                0,
                "wrong_type",
                format!("expected a SolveRequest, got a {kind}"),
                format,
            ));
        }
    };
    if let Err(e) = req.validate() {
        return Err(refuse(
            req.request_id,
            e.reason(),
            format!("invalid request: {e}"),
            format,
        ));
    }
    if usize::from(req.horizon) > max_horizon {
        return Err(refuse(
            req.request_id,
            "out_of_range",
            format!(
                "horizon {} above this node's maximum {max_horizon}",
                req.horizon
            ),
            format,
        ));
    }
    Ok((req, format))
}
