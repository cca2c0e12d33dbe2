//! Typed ports. Each topic is three iceoryx2 services: the pub-sub service that carries the
//! samples and the two event services its declaration names ([`skyloop_types::topics::Topic`]),
//! which wake subscribers, so that waiting is a blocking call and never a polling loop. The
//! first is notified after every sample, for the readers on the critical path; the second
//! after every [`BATCH_TICKS`]-th sample and the last one, for the readers that drain a batch
//! per wake-up (the logger, and in lockstep the nodes that publish ahead of time).
//!
//! Transport is zero-copy; receiving copies the sample (< 200 B) out of shared memory, so a
//! shell never holds a slot of the publisher's segment and cannot exhaust its loans
//! ([`Subscriber::next_with`] reads a large sample in place instead).

use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::AtomicU64;
use std::sync::atomic::Ordering::Relaxed;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::*;
use iceoryx2::service::port_factory::{event, publish_subscribe};

use crate::clock::monotonic_ns;
use crate::error::{Result, RuntimeError};
use crate::message::Message;
use skyloop_types::flags;

use crate::stats::Notified;

type PubSubService<T> = publish_subscribe::PortFactory<ipc::Service, T, ()>;
type EventService = event::PortFactory<ipc::Service>;

/// A subscriber woken by batch ([`Wake::Batch`]) is woken after every sample whose tick is a
/// multiple of this, and after the last (END). 16 ms of a lockstep run at 1 kHz: a batch reader
/// falls at most this far behind, well inside the 64 samples its buffer may hold.
pub const BATCH_TICKS: u64 = 16;

/// Which of a topic's event services wakes a subscriber.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum Wake {
    /// After every sample.
    #[default]
    EverySample,
    /// After every [`BATCH_TICKS`]-th sample and the last: for a reader that is happy to
    /// catch up a batch at a time (a recorder, a node computing ahead of the state).
    Batch,
    /// As [`Batch`](Self::Batch), for an input expected to be there when it is read (published
    /// ahead, or announced by another input): a wait for it also re-checks every
    /// [`BATCH_POLL`](crate::wait::BATCH_POLL), in case its producer is behind.
    Polled,
}

/// The names of a topic's services: its samples, and its per-sample and per-batch events.
#[derive(Debug, Clone)]
pub(crate) struct TopicServices {
    pub data: String,
    pub event: String,
    pub batch: String,
}

fn service_name_of(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|e| RuntimeError::InvalidName {
        what: "service name",
        value: name.to_owned(),
        reason: format!("{e:?}"),
    })
}

/// Sizes fixed when a topic's service is *created*. Whoever opens it later must ask for no
/// more than these (iceoryx2 treats them as minimum requirements on open), so every process
/// of a graph must use the same limits: the defaults are that contract.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ServiceLimits {
    /// Samples a publisher keeps for subscribers that join late (delivered on its next
    /// publish or `update_connections`).
    pub history_size: usize,
    /// Largest buffer any subscriber of the topic may ask for.
    pub subscriber_max_buffer_size: usize,
    pub max_subscribers: usize,
    /// Every node publishes on the heartbeat topic, hence more than one or two.
    pub max_publishers: usize,
    pub max_nodes: usize,
}

impl Default for ServiceLimits {
    fn default() -> Self {
        Self {
            history_size: 1,
            // A data segment holds about max_subscribers * (buffer + 2) samples of < 300 B,
            // ~10 MB of address space per publisher, of which only the samples in flight are
            // ever touched: room for the logger's queues of a stall budget
            // (`LogParams::queue_depth`).
            subscriber_max_buffer_size: skyloop_types::topics::MAX_QUEUE_DEPTH,
            max_subscribers: 16,
            max_publishers: 16,
            max_nodes: 32,
        }
    }
}

/// Opens (or creates) a topic's sample service with the run's limits.
fn open_data<T: Message>(
    node: &Node<ipc::Service>,
    name: &str,
    limits: &ServiceLimits,
) -> Result<PubSubService<T>> {
    node.service_builder(&service_name_of(name)?)
        .publish_subscribe::<T>()
        .history_size(limits.history_size)
        .subscriber_max_buffer_size(limits.subscriber_max_buffer_size)
        .max_subscribers(limits.max_subscribers)
        .max_publishers(limits.max_publishers)
        .max_nodes(limits.max_nodes)
        // A slow subscriber loses its oldest samples instead of blocking the publisher: the
        // plant (or the vehicle link) must never stall on a lagging logger.
        .enable_safe_overflow(true)
        .open_or_create()
        .map_err(|e| RuntimeError::ipc(format!("opening service {name}"), e))
}

/// Opens (or creates) one of a topic's event services with the run's limits.
fn open_event(
    node: &Node<ipc::Service>,
    name: &str,
    limits: &ServiceLimits,
) -> Result<EventService> {
    node.service_builder(&service_name_of(name)?)
        .event()
        .max_listeners(limits.max_subscribers)
        .max_notifiers(limits.max_publishers)
        .max_nodes(limits.max_nodes)
        .open_or_create()
        .map_err(|e| RuntimeError::ipc(format!("opening event service {name}"), e))
}

fn notifier_on(service: &EventService, name: &str) -> Result<Notifier<ipc::Service>> {
    service
        .notifier_builder()
        .create()
        .map_err(|e| RuntimeError::ipc(format!("creating a notifier on {name}"), e))
}

/// Publishes `T` on one topic and wakes its subscribers.
#[derive(Debug)]
pub struct Publisher<T: Message> {
    service_name: String,
    publisher: iceoryx2::port::publisher::Publisher<ipc::Service, T, ()>,
    notifier: Notifier<ipc::Service>,
    batch_notifier: Notifier<ipc::Service>,
    /// What its notifications count as: the tick's, or supervision's (heartbeats).
    counted: [Notified; 2],
    /// Samples sent, for the node's counts ([`crate::stats::NodeCounts`]); none for heartbeats.
    published: Option<Arc<AtomicU64>>,
    data: PubSubService<T>,
    _wake: [EventService; 2],
}

impl<T: Message> Publisher<T> {
    pub(crate) fn create(
        node: &Node<ipc::Service>,
        services: TopicServices,
        limits: &ServiceLimits,
    ) -> Result<Self> {
        let data = open_data::<T>(node, &services.data, limits)?;
        let wake = open_event(node, &services.event, limits)?;
        let batch = open_event(node, &services.batch, limits)?;
        let service_name = services.data;
        let publisher = data
            .publisher_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("creating a publisher on {service_name}"), e))?;
        let notifier = notifier_on(&wake, &services.event)?;
        let batch_notifier = notifier_on(&batch, &services.batch)?;
        let publisher = Self {
            published: Some(crate::stats::published_counter(&service_name)),
            service_name,
            publisher,
            notifier,
            batch_notifier,
            counted: [Notified::Sample, Notified::Batch],
            data,
            _wake: [wake, batch],
        };
        // Wake blocked subscribers so they connect to this publisher now. A publisher takes
        // its samples along when it is dropped, except from subscribers already connected
        // (those keep them as an "expired connection"); connecting early narrows that window.
        publisher.notify()?;
        Ok(publisher)
    }

    /// Its notifications are supervision's, not the tick's ([`IpcCounts`](crate::stats::IpcCounts)).
    pub(crate) fn for_supervision(mut self) -> Self {
        self.counted = [Notified::Supervision; 2];
        self.published = None;
        self
    }

    /// `skyloop/<vehicle>/<topic>`.
    pub fn service_name(&self) -> &str {
        &self.service_name
    }

    /// Stamps `header.t_pub_ns` (CLOCK_MONOTONIC, taken in shared memory right before the
    /// send), publishes, then notifies. `seq`, `t_sim_ns`, `source` and `flags` are the
    /// caller's. Returns how many subscribers received the sample.
    pub fn publish(&self, sample: T) -> Result<usize> {
        self.send(sample).map(|(delivered, _)| delivered)
    }

    /// [`publish`](Self::publish), returning the `t_pub_ns` stamped into the sample instead of
    /// the subscriber count: for a publisher that measures the latency of a reply to it.
    pub fn publish_stamped(&self, sample: T) -> Result<u64> {
        self.send(sample).map(|(_, t_pub_ns)| t_pub_ns)
    }

    fn send(&self, sample: T) -> Result<(usize, u64)> {
        let h = *sample.header();
        let batch_due = h.seq.is_multiple_of(BATCH_TICKS) || h.flags & flags::END != 0;
        let mut slot = self
            .publisher
            .loan_uninit()
            .map_err(|e| {
                RuntimeError::ipc(format!("loaning a sample on {}", self.service_name), e)
            })?
            .write_payload(sample);
        let t_pub_ns = monotonic_ns();
        slot.payload_mut().header_mut().t_pub_ns = t_pub_ns;
        let delivered = slot
            .send()
            .map_err(|e| RuntimeError::ipc(format!("publishing on {}", self.service_name), e))?;
        if let Some(n) = &self.published {
            n.fetch_add(1, Relaxed);
        }
        // Notify after the send: a subscriber woken by this event is sure to find the sample.
        self.count(&self.notifier, self.counted[0])?;
        if batch_due {
            self.count(&self.batch_notifier, self.counted[1])?;
        }
        Ok((delivered, t_pub_ns))
    }

    /// Connects subscribers that joined since the last publish, hands them the history, and
    /// wakes them. Publishing does this implicitly; call it when a late joiner must get the
    /// last sample while this publisher has nothing new to say (e.g. the plant blocked at tick 0).
    pub fn update_connections(&self) -> Result<()> {
        self.publisher.update_connections().map_err(|e| {
            RuntimeError::ipc(format!("updating connections of {}", self.service_name), e)
        })?;
        self.notify()
    }

    /// Subscribers currently registered on the topic (any node of the prefix).
    pub fn subscriber_count(&self) -> usize {
        self.data.dynamic_config().number_of_subscribers()
    }

    /// The names of the nodes whose subscribers are registered on the topic (a subscriber of
    /// an outside node may have none).
    pub fn reader_names(&self) -> Vec<String> {
        let mut names = Vec::new();
        self.data.dynamic_config().list_subscribers(|s| {
            names.push(s.subscriber_name.as_str().to_owned());
            CallbackProgression::Continue
        });
        names
    }

    /// Wakes every subscriber, on both events (a new publisher, a new connection).
    fn notify(&self) -> Result<()> {
        self.count(&self.notifier, self.counted[0])?;
        self.count(&self.batch_notifier, self.counted[1])
    }

    fn count(&self, notifier: &Notifier<ipc::Service>, counted: Notified) -> Result<()> {
        let service = &self.service_name;
        let listeners = notifier
            .notify()
            .map_err(|e| RuntimeError::ipc(format!("notifying subscribers of {service}"), e))?;
        crate::stats::IpcCounts::add_notified(listeners, counted);
        Ok(())
    }
}

/// How one subscriber buffers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SubscriberOptions {
    /// Samples held before the oldest is overwritten. At most
    /// [`ServiceLimits::subscriber_max_buffer_size`].
    pub buffer_size: usize,
    /// Past samples wanted on joining (at most [`ServiceLimits::history_size`] and `buffer_size`).
    pub history: usize,
    /// Which event wakes it.
    pub wake: Wake,
}

impl Default for SubscriberOptions {
    fn default() -> Self {
        // Lockstep consumers read every tick; 16 leaves room for a publisher that runs a few
        // ticks ahead (wind, mission) without losing any.
        Self {
            buffer_size: 16,
            history: 1,
            wake: Wake::EverySample,
        }
    }
}

/// Receives `T` from one topic; attach it to a [`WaitList`](crate::WaitList) to block until
/// something arrives.
#[derive(Debug)]
pub struct Subscriber<T: Message> {
    service_name: String,
    subscriber: iceoryx2::port::subscriber::Subscriber<ipc::Service, T, ()>,
    listener: Listener<ipc::Service>,
    /// A sample taken out of the queue but not yet handed to the caller (see
    /// [`Subscriber::put_back`]): `wait_for_seq` keeps the sample that overtook the wanted tick.
    held: Cell<Option<T>>,
    /// The seq of the newest sample received, for the errors of a wait that timed out.
    last_seq: Cell<Option<u64>>,
    wake: Wake,
    data: PubSubService<T>,
    _wake: EventService,
}

impl<T: Message> Subscriber<T> {
    pub(crate) fn create(
        node: &Node<ipc::Service>,
        services: TopicServices,
        limits: &ServiceLimits,
        options: SubscriberOptions,
    ) -> Result<Self> {
        let service_name = services.data.clone();
        if options.buffer_size == 0 || options.buffer_size > limits.subscriber_max_buffer_size {
            return Err(RuntimeError::InvalidOption {
                service: service_name,
                reason: format!(
                    "buffer_size {} must be in 1..={}",
                    options.buffer_size, limits.subscriber_max_buffer_size
                ),
            });
        }
        let history = options
            .history
            .min(limits.history_size)
            .min(options.buffer_size);
        let data = open_data::<T>(node, &services.data, limits)?;
        let event = match options.wake {
            Wake::EverySample => &services.event,
            Wake::Batch | Wake::Polled => &services.batch,
        };
        let wake = open_event(node, event, limits)?;
        // Named after its node, so that a publisher can tell which nodes have subscribed
        // (`Publisher::reader_names`), not only how many.
        let port_name =
            PortName::new(node.name().as_str()).unwrap_or_else(|_| PortName::new_empty());
        let subscriber = data
            .subscriber_builder()
            .name(&port_name)
            .buffer_size(options.buffer_size)
            .history_request(history)
            .create()
            .map_err(|e| {
                RuntimeError::ipc(format!("creating a subscriber on {service_name}"), e)
            })?;
        let listener = wake
            .listener_builder()
            .create()
            .map_err(|e| RuntimeError::ipc(format!("creating a listener on {service_name}"), e))?;
        Ok(Self {
            service_name,
            subscriber,
            listener,
            held: Cell::new(None),
            last_seq: Cell::new(None),
            wake: options.wake,
            data,
            _wake: wake,
        })
    }

    /// `skyloop/<vehicle>/<topic>`.
    pub fn service_name(&self) -> &str {
        &self.service_name
    }

    /// Which of the topic's events wakes it.
    pub fn wake(&self) -> Wake {
        self.wake
    }

    /// The oldest unread sample, if any. Never blocks.
    pub fn next(&self) -> Result<Option<T>> {
        self.next_with(|sample| *sample)
    }

    /// The oldest unread sample, read in place in shared memory by `read` (zero-copy: for
    /// large samples, of which `read` looks at a few fields). Never blocks.
    pub fn next_with<R>(&self, read: impl FnOnce(&T) -> R) -> Result<Option<R>> {
        if let Some(sample) = self.held.take() {
            return Ok(Some(read(&sample)));
        }
        match self.subscriber.receive() {
            Ok(sample) => Ok(sample.map(|s| {
                self.last_seq.set(Some(s.payload().header().seq));
                read(s.payload())
            })),
            Err(e) => Err(RuntimeError::ipc(
                format!("receiving on {}", self.service_name),
                e,
            )),
        }
    }

    /// Drains the queue and returns the newest sample (real-time consumers: only the freshest
    /// input matters). Never blocks.
    pub fn latest(&self) -> Result<Option<T>> {
        let mut newest = None;
        while let Some(sample) = self.next()? {
            newest = Some(sample);
        }
        Ok(newest)
    }

    /// The seq of the newest sample received so far.
    pub fn last_seq(&self) -> Option<u64> {
        self.last_seq.get()
    }

    /// True if [`next`](Self::next) would return a sample.
    pub fn has_samples(&self) -> Result<bool> {
        if self.held.get().is_some() {
            return Ok(true);
        }
        self.subscriber.has_samples().map_err(|e| {
            RuntimeError::ipc(format!("checking {} for samples", self.service_name), e)
        })
    }

    /// Publishers currently registered on the topic (any node of the prefix).
    pub fn publisher_count(&self) -> usize {
        self.data.dynamic_config().number_of_publishers()
    }

    /// Makes `sample` the next one returned. Holds one sample; a second put-back replaces it.
    pub(crate) fn put_back(&self, sample: T) {
        self.held.set(Some(sample));
    }

    /// Consumes pending wake-ups without waiting: for a subscriber that is read but not waited on.
    pub fn drain_wakeups(&self) -> Result<()> {
        self.listener.try_wait(|_| {}).map(|_| ()).map_err(|e| {
            RuntimeError::ipc(format!("draining wake-ups of {}", self.service_name), e)
        })
    }

    pub(crate) fn listener(&self) -> &Listener<ipc::Service> {
        &self.listener
    }
}
