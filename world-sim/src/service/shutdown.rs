//! The stop flag every wait of the service listens to.

use tokio::sync::watch;

/// Resolves once `true` is sent on the shutdown channel; never if the sender is dropped
/// without sending it.
pub(crate) async fn shutdown_requested(rx: &mut watch::Receiver<bool>) {
    loop {
        if *rx.borrow_and_update() {
            return;
        }
        if rx.changed().await.is_err() {
            std::future::pending::<()>().await;
        }
    }
}
